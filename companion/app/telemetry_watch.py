"""Requested telemetry that must arrive: re-requested when it does not (pure).

A real ArduCopter streams nothing but HEARTBEAT, STATUSTEXT and a few others on a fresh link
(its ``SRn_*`` stream rates are 0 on the SITL's TCP port), so everything the companion reads
is asked for with SET_MESSAGE_INTERVAL. ArduCopter 4.0 SITL was seen to ACK such a request sent
in the first 50 ms of a connection and then not stream the message (facts probed on the real
SITL, docs/companion.md "Readiness"); after a reboot it forgets every interval. So
:class:`TelemetryWatch` remembers what was asked since the link came up (or the vehicle
rebooted), and a message that has not arrived ``retry_after_s`` (monotonic) after its request is
asked for again, at most ``attempts`` times in all. A message the vehicle refuses
(COMMAND_ACK DENIED / UNSUPPORTED / FAILED, e.g. HIGHRES_IMU on ArduCopter 4.0, or
EKF_STATUS_REPORT on a mock without it) or that never came after the last attempt is *given
up*: readiness then treats it as a signal this vehicle does not send
(:meth:`companion.app.readiness.ReadinessCheck.not_sent`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["TelemetryWatch"]


@dataclass
class _Asked:
    rate_hz: float
    at_s: float
    attempts: int = 1


class TelemetryWatch:
    """What was requested and has not arrived yet (see the module notes).

    Parameters
    ----------
    retry_after_s : float
        Monotonic seconds to wait for a requested message before asking again.
    attempts : int
        Requests in all before the message is given up.
    """

    def __init__(self, retry_after_s: float = 2.0, attempts: int = 3) -> None:
        self.retry_after_s = retry_after_s
        self.attempts = attempts
        self._asked: dict[int, _Asked] = {}
        self.arrived: set[int] = set()
        self.given_up: set[int] = set()
        self.re_requests = 0

    def requested(self, requests: Iterable[tuple[int, float]], now_s: float) -> None:
        """The requests just sent (link up, recovered, a reboot): arrivals count from now."""
        for mid, hz in requests:
            if hz <= 0:
                continue
            self._asked[mid] = _Asked(hz, now_s)
            self.arrived.discard(mid)
            self.given_up.discard(mid)

    def restart(self) -> None:
        """The vehicle restarted: nothing it sent before counts."""
        self._asked.clear()
        self.arrived.clear()
        self.given_up.clear()

    def on_message(self, msg_id: int) -> None:
        """A message of the vehicle arrived."""
        if msg_id in self._asked:
            self.arrived.add(msg_id)
            del self._asked[msg_id]
            self.given_up.discard(msg_id)

    def on_refused(self, msg_id: int) -> None:
        """The vehicle refused to stream ``msg_id``: given up."""
        if msg_id in self.arrived:
            return
        self._asked.pop(msg_id, None)
        self.given_up.add(msg_id)

    def due(self, now_s: float) -> list[tuple[int, float]]:
        """The requests to send again now (and those given up are moved aside)."""
        out: list[tuple[int, float]] = []
        for mid, a in list(self._asked.items()):
            if now_s - a.at_s < self.retry_after_s:
                continue
            if a.attempts >= self.attempts:
                del self._asked[mid]
                self.given_up.add(mid)
                continue
            a.attempts += 1
            a.at_s = now_s
            self.re_requests += 1
            out.append((mid, a.rate_hz))
        return out
