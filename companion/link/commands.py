"""MAVLink commands with MAVSDK-style retries, and builders for the commands the companion uses.

API
---
Builders return a frozen :class:`CommandSpec` (no target yet; the endpoint fills it in):
``change_speed(speed_m_s)``, ``reposition(lat_deg, lon_deg, alt_m)`` (COMMAND_INT),
``land()``, ``arm()`` / ``disarm()``, ``takeoff(alt_m)``, ``return_to_launch()``,
``set_message_interval(message_id, rate_hz)``, ``request_message(message_id)``.

:class:`CommandSender` (pure, time passed in):

* ``submit(spec, now_s, supersede=False) -> int`` queues a command and returns its handle.
  Only one command per command id is in flight (like MAVSDK); others wait in FIFO order.
  ``supersede=True`` drops queued (not yet sent) commands with the same id: the newest
  setpoint wins.
* ``take_outgoing() -> list[Outgoing]``: what to transmit now (spec + ``confirmation``).
* ``on_ack(command, result, progress, now_s) -> list[CommandEvent]`` for every COMMAND_ACK.
* ``poll(now_s) -> list[CommandEvent]`` on timers: re-sends after ``timeout_s`` (0.5 s) up to
  ``retries`` (3) times with ``confirmation`` incremented, then fails.
* ``deadline_s() -> float | None``.

Results: ACCEPTED -> :class:`CommandAccepted`; IN_PROGRESS -> :class:`CommandProgress` and
keep waiting (up to ``in_progress_timeout_s`` without news); DENIED, UNSUPPORTED, FAILED,
TEMPORARILY_REJECTED, CANCELLED and timeouts -> :class:`CommandFailed`, whose ``message`` is a
one-line explanation and ``as_error()`` a :class:`CommandFailedError`. COMMAND_LONG_ONLY /
COMMAND_INT_ONLY switch the encoding once and retry.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

from companion.mavlink.dialect import mavlink2

__all__ = [
    "DEFAULT_RETRIES",
    "DEFAULT_TIMEOUT_S",
    "CommandAccepted",
    "CommandEvent",
    "CommandFailed",
    "CommandFailedError",
    "CommandProgress",
    "CommandSender",
    "CommandSpec",
    "Outgoing",
    "arm",
    "change_speed",
    "command_name",
    "disarm",
    "land",
    "reposition",
    "request_message",
    "result_name",
    "return_to_launch",
    "set_message_interval",
    "takeoff",
]

DEFAULT_TIMEOUT_S = 0.5
DEFAULT_RETRIES = 3
DEFAULT_IN_PROGRESS_TIMEOUT_S = 3.0

MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
ARM_FORCE_MAGIC = 21196.0

RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4
RESULT_IN_PROGRESS = 5
RESULT_CANCELLED = 6
RESULT_COMMAND_LONG_ONLY = 7
RESULT_COMMAND_INT_ONLY = 8

NAN = math.nan


def command_name(command: int) -> str:
    """``MAV_CMD_DO_CHANGE_SPEED`` style name (or ``MAV_CMD_<n>`` if unknown)."""
    entry = mavlink2.enums.get("MAV_CMD", {}).get(command)
    return str(entry.name) if entry is not None else f"MAV_CMD_{command}"


def result_name(result: int) -> str:
    """``MAV_RESULT_DENIED`` style name (``DENIED``)."""
    entry = mavlink2.enums.get("MAV_RESULT", {}).get(result)
    name = str(entry.name) if entry is not None else f"MAV_RESULT_{result}"
    return name.removeprefix("MAV_RESULT_")


@dataclass(frozen=True, slots=True)
class CommandSpec:
    """One MAV_CMD with its seven parameters.

    Attributes
    ----------
    command : int
        MAV_CMD id.
    params : tuple[float, ...]
        ``param1`` .. ``param7``. For COMMAND_INT, ``param5``/``param6`` are degrees and are
        sent as ``x``/``y`` = degrees × 1e7, ``param7`` as ``z``.
    use_int : bool
        Send as COMMAND_INT (with ``frame``) rather than COMMAND_LONG.
    frame : int
        MAV_FRAME for COMMAND_INT.
    target_system, target_component : int
        0 for the system: the endpoint fills in the vehicle's system id / component 1.
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    use_int: bool = False
    frame: int = 0
    target_system: int = 0
    target_component: int = 0

    @property
    def name(self) -> str:
        """Human name of the command."""
        return command_name(self.command)

    def int_xy(self) -> tuple[int, int]:
        """``param5``/``param6`` as COMMAND_INT ``x``/``y`` (degE7, NaN -> 0)."""
        p5, p6 = self.params[4], self.params[5]
        x = 0 if math.isnan(p5) else round(p5 * 1e7)
        y = 0 if math.isnan(p6) else round(p6 * 1e7)
        return x, y


def _spec(command: int, *params: float, use_int: bool = False, frame: int = 0) -> CommandSpec:
    full = [*params] + [0.0] * (7 - len(params))
    p = (full[0], full[1], full[2], full[3], full[4], full[5], full[6])
    return CommandSpec(command, p, use_int=use_int, frame=frame)


def change_speed(speed_m_s: float, *, ground: bool = True) -> CommandSpec:
    """MAV_CMD_DO_CHANGE_SPEED: p1 speed type (1 ground, 0 air), p2 m/s, p3 throttle -1."""
    if not math.isfinite(speed_m_s) or speed_m_s < -1.0:
        raise ValueError(f"speed_m_s must be finite and >= -1 (got {speed_m_s})")
    return _spec(MAV_CMD_DO_CHANGE_SPEED, 1.0 if ground else 0.0, speed_m_s, -1.0)


def reposition(
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    *,
    speed_m_s: float = -1.0,
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
) -> CommandSpec:
    """MAV_CMD_DO_REPOSITION as COMMAND_INT: go to lat/lon/alt (p1 speed, p2 change-mode flag)."""
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise ValueError(f"bad position lat={lat_deg} lon={lon_deg}")
    return _spec(
        MAV_CMD_DO_REPOSITION,
        speed_m_s,
        1.0,
        0.0,
        NAN,
        lat_deg,
        lon_deg,
        alt_m,
        use_int=True,
        frame=frame,
    )


def land(lat_deg: float | None = None, lon_deg: float | None = None) -> CommandSpec:
    """MAV_CMD_NAV_LAND here (NaN position) or at lat/lon."""
    lat = NAN if lat_deg is None else lat_deg
    lon = NAN if lon_deg is None else lon_deg
    return _spec(MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, NAN, lat, lon, 0.0)


def arm(*, force: bool = False) -> CommandSpec:
    """MAV_CMD_COMPONENT_ARM_DISARM with p1 = 1."""
    return _spec(MAV_CMD_COMPONENT_ARM_DISARM, 1.0, ARM_FORCE_MAGIC if force else 0.0)


def disarm(*, force: bool = False) -> CommandSpec:
    """MAV_CMD_COMPONENT_ARM_DISARM with p1 = 0."""
    return _spec(MAV_CMD_COMPONENT_ARM_DISARM, 0.0, ARM_FORCE_MAGIC if force else 0.0)


def takeoff(alt_m: float) -> CommandSpec:
    """MAV_CMD_NAV_TAKEOFF to ``alt_m`` above home (p7), here (NaN lat/lon)."""
    if not math.isfinite(alt_m) or alt_m <= 0:
        raise ValueError(f"takeoff altitude must be positive (got {alt_m})")
    return _spec(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, NAN, NAN, NAN, alt_m)


def return_to_launch() -> CommandSpec:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH."""
    return _spec(MAV_CMD_NAV_RETURN_TO_LAUNCH)


def set_message_interval(message_id: int, rate_hz: float) -> CommandSpec:
    """MAV_CMD_SET_MESSAGE_INTERVAL: p1 message id, p2 interval µs (-1 disables if rate ≤ 0)."""
    interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0
    return _spec(MAV_CMD_SET_MESSAGE_INTERVAL, float(message_id), interval_us)


def request_message(message_id: int, *params: float) -> CommandSpec:
    """MAV_CMD_REQUEST_MESSAGE: p1 message id, p2.. optional message-specific parameters."""
    return _spec(MAV_CMD_REQUEST_MESSAGE, float(message_id), *params)


class CommandFailedError(RuntimeError):
    """A command was finally refused or timed out."""


@dataclass(frozen=True, slots=True)
class CommandAccepted:
    """COMMAND_ACK with MAV_RESULT_ACCEPTED."""

    handle: int
    spec: CommandSpec
    attempts: int
    at_s: float


@dataclass(frozen=True, slots=True)
class CommandProgress:
    """COMMAND_ACK with MAV_RESULT_IN_PROGRESS (the sender keeps waiting)."""

    handle: int
    spec: CommandSpec
    progress_pct: int
    at_s: float


@dataclass(frozen=True, slots=True)
class CommandFailed:
    """Final failure: refused (``result`` set) or no answer (``result`` None)."""

    handle: int
    spec: CommandSpec
    reason: str
    result: int | None
    attempts: int
    at_s: float

    @property
    def message(self) -> str:
        """One line for logs and the operator."""
        tries = f"{self.attempts} attempt{'s' if self.attempts != 1 else ''}"
        return f"{self.spec.name} ({self.spec.command}) failed: {self.reason} after {tries}"

    def as_error(self) -> CommandFailedError:
        """The failure as an exception (for callers that await a command)."""
        return CommandFailedError(self.message)


CommandEvent = CommandAccepted | CommandProgress | CommandFailed


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A command to transmit now."""

    handle: int
    spec: CommandSpec
    confirmation: int


@dataclass(slots=True)
class _Pending:
    handle: int
    spec: CommandSpec
    attempts: int = 0
    deadline_s: float = math.inf
    in_progress: bool = False
    switched_encoding: bool = False


class CommandSender:
    """Sends commands, waits for COMMAND_ACK, retries like MAVSDK.

    Parameters
    ----------
    timeout_s : float
        Wait for an ACK this long before re-sending (MAVSDK: 0.5 s).
    retries : int
        Re-sends after the first attempt (MAVSDK: 3).
    in_progress_timeout_s : float
        After IN_PROGRESS, how long to wait for the next ACK before failing.
    """

    def __init__(
        self,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        in_progress_timeout_s: float = DEFAULT_IN_PROGRESS_TIMEOUT_S,
    ) -> None:
        if timeout_s <= 0 or retries < 0 or in_progress_timeout_s <= 0:
            raise ValueError("timeouts must be positive and retries >= 0")
        self.timeout_s = timeout_s
        self.retries = retries
        self.in_progress_timeout_s = in_progress_timeout_s
        self._next_handle = 1
        self._inflight: dict[int, _Pending] = {}
        self._queues: dict[int, deque[_Pending]] = {}
        self._out: list[Outgoing] = []
        self.sent = 0
        self.acks_unmatched = 0

    def submit(self, spec: CommandSpec, now_s: float, *, supersede: bool = False) -> int:
        """Queue ``spec``; returns its handle (appears in the events about it)."""
        handle = self._next_handle
        self._next_handle += 1
        pending = _Pending(handle, spec)
        queue = self._queues.setdefault(spec.command, deque())
        if supersede:
            queue.clear()
        queue.append(pending)
        self._start_next(spec.command, now_s)
        return handle

    def pending_count(self) -> int:
        """Commands in flight or queued."""
        return len(self._inflight) + sum(len(q) for q in self._queues.values())

    def _transmit(self, p: _Pending, now_s: float) -> None:
        p.attempts += 1
        p.deadline_s = now_s + self.timeout_s
        self._out.append(Outgoing(p.handle, p.spec, p.attempts - 1))
        self.sent += 1

    def _start_next(self, command: int, now_s: float) -> None:
        if command in self._inflight:
            return
        queue = self._queues.get(command)
        if not queue:
            return
        p = queue.popleft()
        self._inflight[command] = p
        self._transmit(p, now_s)

    def take_outgoing(self) -> list[Outgoing]:
        """Commands to put on the wire now (first sends and re-sends)."""
        out, self._out = self._out, []
        return out

    def _finish(self, command: int, now_s: float) -> None:
        self._inflight.pop(command, None)
        self._start_next(command, now_s)

    def on_ack(self, command: int, result: int, progress: int, now_s: float) -> list[CommandEvent]:
        """Handle one COMMAND_ACK (already filtered for our system/component)."""
        p = self._inflight.get(command)
        if p is None:
            self.acks_unmatched += 1
            return []
        if result == RESULT_ACCEPTED:
            self._finish(command, now_s)
            return [CommandAccepted(p.handle, p.spec, p.attempts, now_s)]
        if result == RESULT_IN_PROGRESS:
            p.in_progress = True
            p.deadline_s = now_s + self.in_progress_timeout_s
            pct = progress if 0 <= progress <= 100 else -1
            return [CommandProgress(p.handle, p.spec, pct, now_s)]
        if (
            result in (RESULT_COMMAND_LONG_ONLY, RESULT_COMMAND_INT_ONLY)
            and not p.switched_encoding
        ):
            p.switched_encoding = True
            p.spec = replace(p.spec, use_int=result == RESULT_COMMAND_INT_ONLY)
            self._transmit(p, now_s)
            return []
        self._finish(command, now_s)
        reason = f"{result_name(result)} by the vehicle"
        return [CommandFailed(p.handle, p.spec, reason, result, p.attempts, now_s)]

    def poll(self, now_s: float) -> list[CommandEvent]:
        """Re-send or fail commands whose ACK is overdue."""
        events: list[CommandEvent] = []
        for command, p in list(self._inflight.items()):
            if now_s < p.deadline_s:
                continue
            if p.in_progress:
                self._finish(command, now_s)
                reason = f"no answer for {self.in_progress_timeout_s:g} s after IN_PROGRESS"
                events.append(CommandFailed(p.handle, p.spec, reason, None, p.attempts, now_s))
            elif p.attempts <= self.retries:
                self._transmit(p, now_s)
            else:
                self._finish(command, now_s)
                reason = f"no COMMAND_ACK within {self.timeout_s:g} s"
                events.append(CommandFailed(p.handle, p.spec, reason, None, p.attempts, now_s))
        return events

    def cancel_all(self, now_s: float, reason: str) -> list[CommandEvent]:
        """Fail every in-flight and queued command (e.g. on link loss)."""
        events: list[CommandEvent] = []
        for p in list(self._inflight.values()):
            events.append(CommandFailed(p.handle, p.spec, reason, None, p.attempts, now_s))
        for q in self._queues.values():
            for p in q:
                events.append(CommandFailed(p.handle, p.spec, reason, None, p.attempts, now_s))
            q.clear()
        self._inflight.clear()
        self._out.clear()
        return events

    def deadline_s(self) -> float | None:
        """Earliest ACK deadline among commands in flight."""
        if not self._inflight:
            return None
        return min(p.deadline_s for p in self._inflight.values())
