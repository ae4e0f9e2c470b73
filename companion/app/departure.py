"""The departure gate: a bounded wait for the vehicle's readiness (pure).

The companion does not call its drone ready (:class:`~companion.app.protocol.Status` ``ready``)
before its vehicle is (:class:`~companion.app.readiness.Readiness`): before the first leg, and
again after a reboot or replacement of the vehicle (:mod:`companion.app.reboot`) until the
interrupted leg is resumed. The wait is bounded: ``ready_timeout_s`` (``[swarm]`` in the
configuration, 120 s by default) of monotonic time counted from the vehicle's first heartbeat
(the departure) or from the detected reboot. :meth:`DepartureGate.step` says when the reason
changed (the companion logs and shows it once per change, not every tick), when the vehicle
became ready, and when the wait timed out, with the one-line error
``"drone 2 not ready after 120 s: GPS: no 3D fix; autopilot: PreArm: Need 3D Fix"``.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.app.readiness import Readiness

__all__ = ["DepartureGate", "GateStep"]


@dataclass(frozen=True)
class GateStep:
    """What changed at one :meth:`DepartureGate.step`.

    Attributes
    ----------
    new_reason : str | None
        The reason, when it differs from the one last shown (``None``: unchanged or ready).
    became_ready : bool
        The vehicle is ready now and was not at the previous step (the wait ended).
    timed_out : str | None
        The one-line error when the wait just timed out (once).
    """

    new_reason: str | None = None
    became_ready: bool = False
    timed_out: str | None = None


class DepartureGate:
    """A bounded wait for readiness.

    Parameters
    ----------
    drone_id : int
        Named in the timeout error.
    timeout_s : float
        Longest wait, monotonic seconds from :meth:`start`.
    """

    def __init__(self, drone_id: int, timeout_s: float) -> None:
        self.drone_id = drone_id
        self.timeout_s = timeout_s
        self.since_s: float | None = None
        """When the running wait started (monotonic s); ``None``: no wait running."""
        self.why = ""
        self.reason = ""
        """The reason last shown (``""``: ready or not shown yet)."""
        self.waited_s: list[tuple[str, float]] = []
        """Every finished wait: (why, monotonic seconds it took)."""
        self.expired = False

    @property
    def waiting(self) -> bool:
        """A wait is running."""
        return self.since_s is not None

    def start(self, now_s: float, why: str) -> None:
        """Begin a wait at ``now_s`` (``why``: ``"departure"``, ``"after the reboot"``, ...);
        a wait already running keeps its start."""
        if self.since_s is None:
            self.since_s, self.why, self.reason = now_s, why, ""
            self.expired = False

    def restart(self, now_s: float, why: str) -> None:
        """Begin a new wait at ``now_s`` even if one is running (a reboot during a wait)."""
        self.since_s = None
        self.start(now_s, why)

    def cancel(self) -> None:
        """End the running wait without an outcome (it no longer applies)."""
        self.since_s, self.reason = None, ""

    def step(self, r: Readiness, now_s: float) -> GateStep:
        """Fold the readiness at ``now_s``."""
        if self.since_s is None:
            return GateStep()
        if r.ready:
            self.waited_s.append((self.why, max(0.0, now_s - self.since_s)))
            self.since_s, self.reason = None, ""
            return GateStep(became_ready=True)
        new = r.reason if r.reason != self.reason else None
        self.reason = r.reason
        if not self.expired and now_s - self.since_s >= self.timeout_s:
            self.expired = True
            err = f"drone {self.drone_id} not ready after {self.timeout_s:.0f} s: {r.reason}"
            return GateStep(new_reason=new, timed_out=err)
        return GateStep(new_reason=new)
