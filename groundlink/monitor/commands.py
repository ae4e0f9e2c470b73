"""Ground commands for one vehicle (RTL, LAND): COMMAND_LONG with bounded retries, ACK matching.

Sans-IO: :meth:`CommandSender.request` returns the bytes to send, :meth:`CommandSender.on_frame`
takes every received frame and :meth:`CommandSender.poll` the current time; both return the
retries to send and the commands that finished. The monitor's thin edge puts the bytes on the
link to the address the vehicle was heard from.

Like QGroundControl and MAVSDK, a command is sent from the GCS identity (system 255, component
190) to the vehicle's autopilot (component 1); without a COMMAND_ACK within ``timeout_s`` it is
sent again with ``confirmation`` incremented, at most ``retries`` times; ``MAV_RESULT_IN_PROGRESS``
stops the retries and waits (at most ``in_progress_timeout_s``) for the final result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink.dialect import MESSAGE_IDS, decode_frame, mavlink2
from groundlink.tlog import Frame

GCS_SYSID: Final = 255
GCS_COMPID: Final = 190
AUTOPILOT_COMPID: Final = 1
MAV_CMD_NAV_RETURN_TO_LAUNCH: Final = 20
MAV_CMD_NAV_LAND: Final = 21
MAV_RESULT_ACCEPTED: Final = 0
MAV_RESULT_IN_PROGRESS: Final = 5

COMMAND_NAMES: Final = {MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL", MAV_CMD_NAV_LAND: "LAND"}
RESULT_NAMES: Final = {
    0: "accepted", 1: "temporarily rejected", 2: "denied", 3: "unsupported", 4: "failed",
    5: "in progress", 6: "cancelled", 7: "long only", 8: "int only", 9: "unsupported frame",
}  # fmt: skip
"""MAV_RESULT in words."""

_ACK_ID: Final = MESSAGE_IDS["COMMAND_ACK"]


@dataclass(frozen=True)
class Outgoing:
    """Bytes to send to one vehicle."""

    sysid: int
    data: bytes


@dataclass(frozen=True)
class CommandOutcome:
    """How a command ended."""

    sysid: int
    command: int
    result: int | None
    """MAV_RESULT, or ``None`` when no final COMMAND_ACK arrived."""
    attempts: int

    @property
    def name(self) -> str:
        """``RTL``, ``LAND`` or the command number."""
        return COMMAND_NAMES.get(self.command, str(self.command))

    @property
    def accepted(self) -> bool:
        return self.result == MAV_RESULT_ACCEPTED

    @property
    def text(self) -> str:
        """``RTL to sys 3: accepted`` / ``... no answer after 4 attempts``."""
        if self.result is None:
            how = f"no answer after {self.attempts} attempts"
        else:
            how = RESULT_NAMES.get(self.result, f"result {self.result}")
        return f"{self.name} to sys {self.sysid}: {how}"


@dataclass
class _Pending:
    sysid: int
    command: int
    target_component: int
    params: tuple[float, ...]
    attempts: int
    deadline_s: float
    in_progress: bool = False


class CommandSender:
    """Sends COMMAND_LONGs and matches their COMMAND_ACKs.

    Parameters
    ----------
    timeout_s
        Seconds to wait for an ACK before a retry.
    retries
        Retries after the first attempt (so ``retries + 1`` sends at most).
    in_progress_timeout_s
        Seconds to wait for the final result after ``MAV_RESULT_IN_PROGRESS``.
    """

    def __init__(
        self,
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
        in_progress_timeout_s: float = 10.0,
        sysid: int = GCS_SYSID,
        compid: int = GCS_COMPID,
    ) -> None:
        if timeout_s <= 0 or retries < 0:
            raise ValueError("timeout_s must be positive and retries not negative")
        self.timeout_s = timeout_s
        self.retries = retries
        self.in_progress_timeout_s = in_progress_timeout_s
        self._mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._pending: dict[tuple[int, int], _Pending] = {}

    @property
    def pending(self) -> tuple[tuple[int, int], ...]:
        """(sysid, command) of the commands waiting for an answer."""
        return tuple(self._pending)

    def _pack(self, p: _Pending) -> Outgoing:
        params = list(p.params) + [0.0] * (7 - len(p.params))
        msg = mavlink2.MAVLink_command_long_message(
            p.sysid, p.target_component, p.command, p.attempts - 1, *params
        )
        data = bytes(msg.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        return Outgoing(p.sysid, data)

    def request(
        self,
        sysid: int,
        command: int,
        now_s: float,
        params: tuple[float, ...] = (),
        target_component: int = AUTOPILOT_COMPID,
    ) -> Outgoing:
        """Start ``command`` to ``sysid`` (replacing the same command still pending)."""
        if not 1 <= sysid <= 255:
            raise ValueError(f"bad system id {sysid}")
        p = _Pending(sysid, command, target_component, params, 1, now_s + self.timeout_s)
        self._pending[(sysid, command)] = p
        return self._pack(p)

    def on_frame(self, frame: Frame, now_s: float) -> list[CommandOutcome]:
        """Match a received frame (only COMMAND_ACKs to us matter)."""
        if frame.msgid != _ACK_ID:
            return []
        try:
            msg: Any = decode_frame(frame.raw)
        except Exception:
            return []
        key = (frame.sysid, int(msg.command))
        p = self._pending.get(key)
        if p is None:
            return []
        target = int(getattr(msg, "target_system", 0))
        if target not in (0, self._mav.srcSystem):
            return []
        result = int(msg.result)
        if result == MAV_RESULT_IN_PROGRESS:
            p.in_progress = True
            p.deadline_s = now_s + self.in_progress_timeout_s
            return []
        del self._pending[key]
        return [CommandOutcome(p.sysid, p.command, result, p.attempts)]

    def poll(self, now_s: float) -> tuple[list[Outgoing], list[CommandOutcome]]:
        """Retries now due, and the commands that ran out of attempts."""
        out: list[Outgoing] = []
        done: list[CommandOutcome] = []
        for key, p in list(self._pending.items()):
            if now_s < p.deadline_s:
                continue
            if p.in_progress or p.attempts > self.retries:
                del self._pending[key]
                done.append(CommandOutcome(p.sysid, p.command, None, p.attempts))
                continue
            p.attempts += 1
            p.deadline_s = now_s + self.timeout_s
            out.append(self._pack(p))
        return out, done
