"""What the companion sends its vehicle, and what the vehicle answers (pure; ``--tap``).

With ``python -m tools.sitl_test --tap`` each companion talks to its SITL through a loopback TCP
relay; the relay hands both byte streams to a :class:`CommandTap`, which records every command
(COMMAND_LONG, COMMAND_INT, SET_POSITION_TARGET_GLOBAL_INT), the flight mode the vehicle was
in (its last HEARTBEAT) and the COMMAND_ACK that answered it. :meth:`CommandTap.findings` sums
that up in the words of a failure reason: ``"NAV_TAKEOFF in STABILIZE with NaN in p4,p5,p6: no
ACK x1"``.

Examples
--------
>>> from companion.mavlink.dialect import mavlink2 as M
>>> gcs, ap = M.MAVLink(None, 1, 191), M.MAVLink(None, 1, 1)
>>> tap = CommandTap()
>>> tap.from_vehicle(bytes(ap.heartbeat_encode(2, 3, 0x51, 0, 3).pack(ap)), 0.0)
>>> arm = gcs.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
>>> tap.from_companion(bytes(arm.pack(gcs)), 1.0)
>>> tap.from_vehicle(bytes(ap.command_ack_encode(400, 0).pack(ap)), 1.05)
>>> tap.findings()
['COMPONENT_ARM_DISARM in STABILIZE: ACCEPTED x1']
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace
from typing import Any, Final

from companion.mavlink.dialect import MESSAGE_TYPES, decode_frame, mavlink2
from companion.mavlink.framing import Framer
from companion.mavlink.modes import COPTER_MODES
from tools.sitl.timeline import result_name

__all__ = ["CommandTap", "TappedCommand"]

M = mavlink2
MAX_COMMANDS: Final = 2000
"""Commands kept (a companion retrying forever must not grow the record without bound)."""
_TELEMETRY: Final = {M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_REQUEST_MESSAGE}


@dataclass(frozen=True)
class TappedCommand:
    """One command the companion sent, with the vehicle's mode then and its answer."""

    wall_s: float
    command: int
    via: str
    """``COMMAND_LONG``, ``COMMAND_INT`` or ``SET_POSITION_TARGET_GLOBAL_INT`` (no ACK defined)."""
    params: tuple[float, ...]
    mode: int | None
    result: int | None = None
    """The COMMAND_ACK result; ``None``: no ACK (yet)."""

    @property
    def name(self) -> str:
        """The MAV_CMD name without its prefix, or the message name."""
        if self.via == "SET_POSITION_TARGET_GLOBAL_INT":
            return self.via
        entry = M.enums["MAV_CMD"].get(self.command)
        return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(self.command)

    @property
    def nan_params(self) -> tuple[int, ...]:
        """1-based indices of the NaN params (COMMAND_LONG p1..p7, COMMAND_INT p1..p4)."""
        return tuple(i + 1 for i, p in enumerate(self.params) if math.isnan(p))


class CommandTap:
    """Both directions of one companion-vehicle link (see the module docstring)."""

    def __init__(self) -> None:
        self._up = Framer()
        self._down = Framer()
        self._mode: int | None = None
        self._commands: list[TappedCommand] = []
        self.dropped = 0
        """Commands not kept beyond :data:`MAX_COMMANDS`."""

    def from_companion(self, data: bytes, now_s: float) -> None:
        """Bytes the companion wrote to its vehicle."""
        for msg in self._messages(self._up, data):
            kind = msg.get_type()
            if kind == "COMMAND_LONG":
                params = tuple(float(getattr(msg, f"param{i}")) for i in range(1, 8))
                self._add(TappedCommand(now_s, int(msg.command), kind, params, self._mode))
            elif kind == "COMMAND_INT":
                params = tuple(float(getattr(msg, f"param{i}")) for i in range(1, 5))
                self._add(TappedCommand(now_s, int(msg.command), kind, params, self._mode))
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                params = (
                    float(msg.type_mask),
                    msg.lat_int / 1e7,
                    msg.lon_int / 1e7,
                    float(msg.alt),
                )
                self._add(TappedCommand(now_s, -1, kind, params, self._mode))

    def from_vehicle(self, data: bytes, now_s: float) -> None:
        """Bytes the vehicle wrote to the companion."""
        for msg in self._messages(self._down, data):
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.autopilot != M.MAV_AUTOPILOT_INVALID:
                self._mode = int(msg.custom_mode)
            elif kind == "COMMAND_ACK":
                for i in range(len(self._commands) - 1, -1, -1):
                    c = self._commands[i]
                    if c.command == msg.command and c.via != "SET_POSITION_TARGET_GLOBAL_INT":
                        if c.result is None:
                            self._commands[i] = replace(c, result=int(msg.result))
                        break

    def _add(self, c: TappedCommand) -> None:
        if len(self._commands) < MAX_COMMANDS:
            self._commands.append(c)
        else:
            self.dropped += 1

    @staticmethod
    def _messages(framer: Framer, data: bytes) -> list[Any]:
        out = []
        for frame in framer.feed(data):
            if frame.msgid in MESSAGE_TYPES:
                try:
                    out.append(decode_frame(frame.raw))
                except Exception:  # undecodable frame: dropped (the framer counts bad bytes)
                    continue
        return out

    def commands(self) -> tuple[TappedCommand, ...]:
        """Every command recorded, in order."""
        return tuple(self._commands)

    def findings(self) -> list[str]:
        """One line per (command, mode, NaN params) with its answers counted, in first-sent
        order; telemetry requests left out."""
        counts: dict[str, Counter[str]] = {}
        for c in self._commands:
            if c.command in _TELEMETRY:
                continue
            mode = "?" if c.mode is None else COPTER_MODES.get(c.mode, str(c.mode))
            key = f"{c.name} in {mode}"
            if c.nan_params:
                key += " with NaN in " + ",".join(f"p{i}" for i in c.nan_params)
            if c.via == "SET_POSITION_TARGET_GLOBAL_INT":
                answer = "sent (no ACK defined)"
            else:
                answer = "no ACK" if c.result is None else result_name(c.result)
            counts.setdefault(key, Counter())[answer] += 1
        return [
            f"{key}: " + ", ".join(f"{a} x{n}" for a, n in answers.items())
            for key, answers in counts.items()
        ]
