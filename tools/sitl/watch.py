"""The independent watcher: what a real SITL vehicle really did, from its second MAVLink port.

Sans-IO: :meth:`TruthWatcher.feed` takes the bytes read from SERIAL1 (``5762 + 10 i``) and the
wall time, :meth:`TruthWatcher.outgoing` returns the frames to write, :meth:`TruthWatcher.truth`
the record so far. It never commands the vehicle: it only asks for its own telemetry.

Why it asks (facts measured on ArduCopter V4.0.0-dev SITL, docs/real_sitl.md):

* a SITL MAVLink port streams only HEARTBEAT, TIMESYNC and STATUSTEXT until asked, so the
  watcher sends SET_MESSAGE_INTERVAL for GLOBAL_POSITION_INT and EXTENDED_SYS_STATE;
* a request made in the first moments after connecting can be ACCEPTED and still have no
  effect, and a reboot forgets every request, so a request is re-sent every
  :data:`REQUEST_EVERY_S` until its message arrives (again after a reboot).

What it records (vehicle clock = ``time_boot_ms``, the autopilot's time since power-up):

* departure: the first moment the vehicle is armed (HEARTBEAT ``base_mode`` SAFETY_ARMED) and
  at least :data:`DEPART_ALT_M` above home (GLOBAL_POSITION_INT ``relative_alt``);
* landing: after a departure, EXTENDED_SYS_STATE ``landed_state`` ON_GROUND, or disarmed below
  :data:`LANDED_ALT_M`; the landing position is the last position while landed;
* every STATUSTEXT (PreArm reasons are the autopilot's own words), reboots (``time_boot_ms``
  going backwards), the highest altitude and ground speed.

Sources: MAVLink common.xml (HEARTBEAT base_mode MAV_MODE_FLAG_SAFETY_ARMED = 128,
EXTENDED_SYS_STATE landed_state MAV_LANDED_STATE_ON_GROUND = 1, MAV_CMD_SET_MESSAGE_INTERVAL).

Examples
--------
>>> from companion.mavlink.dialect import mavlink2 as M
>>> ap = M.MAVLink(None, srcSystem=1, srcComponent=1)
>>> w = TruthWatcher()
>>> len(w.outgoing(0.0))  # one SET_MESSAGE_INTERVAL per message asked for
2
>>> hb = ap.heartbeat_encode(2, 3, 0xD1, 4, 4).pack(ap)
>>> pos = ap.global_position_int_encode(60_000, 407469220, -739712200, 40_000, 30_000, 0, 0, 0, 0)
>>> w.feed(bytes(hb) + bytes(pos.pack(ap)), 1.0)
>>> t = w.truth()
>>> t.departure_boot_s, t.armed, t.mode
(60.0, True, 4)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink.dialect import MESSAGE_TYPES, decode_frame, mavlink2
from companion.mavlink.framing import Framer

__all__ = [
    "DEPART_ALT_M",
    "LANDED_ALT_M",
    "REQUEST_EVERY_S",
    "WATCHED_MESSAGES",
    "Flight",
    "Truth",
    "TruthWatcher",
]

M = mavlink2
DEPART_ALT_M: Final = 1.0
"""Armed and this high above home: the drone has departed (is climbing)."""
LANDED_ALT_M: Final = 2.0
"""Disarmed below this height after a departure counts as landed (no EXTENDED_SYS_STATE)."""
REQUEST_EVERY_S: Final = 1.0
"""Wall seconds between re-sent SET_MESSAGE_INTERVAL requests for messages not yet seen."""
WATCHED_MESSAGES: Final[dict[int, float]] = {
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 4.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
}
"""Message id -> rate asked for (Hz of vehicle time; at ``--speedup 5`` five times as many per
wall second)."""
MAX_TEXTS: Final = 300
"""STATUSTEXTs kept (the first ones: boot and PreArm reasons come first)."""
WATCHER_SYSID: Final = 254
WATCHER_COMPID: Final = 190  # MAV_COMP_ID_MISSIONPLANNER
_ARMED: Final = M.MAV_MODE_FLAG_SAFETY_ARMED
_ON_GROUND: Final = M.MAV_LANDED_STATE_ON_GROUND


@dataclass(frozen=True)
class Flight:
    """One take-off to landing, on the vehicle clock (seconds since its boot)."""

    departure_boot_s: float
    departure_wall_s: float
    landed_boot_s: float | None = None
    landed_wall_s: float | None = None
    landed_lat_deg: float | None = None
    landed_lon_deg: float | None = None


@dataclass(frozen=True)
class Truth:
    """What the watcher saw, so far."""

    connected: bool
    heartbeats: int
    autopilot: int | None
    mode: int | None
    armed: bool
    first_boot_s: float | None
    last_boot_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    rel_alt_m: float | None
    landed_state: int | None
    flights: tuple[Flight, ...]
    max_rel_alt_m: float
    max_ground_speed_m_s: float
    reboots: int
    texts: tuple[tuple[float | None, int, str], ...]
    """``(vehicle s or None, severity, text)`` of every STATUSTEXT (the first :data:`MAX_TEXTS`)."""
    bad_bytes: int
    """Bytes that were not valid frames (SITL prints its console banner on SERIAL0/1)."""
    undecodable: int
    """Valid frames the dialect could not unpack (dropped)."""

    @property
    def departure_boot_s(self) -> float | None:
        """The first departure's vehicle time (``None``: never departed)."""
        return self.flights[0].departure_boot_s if self.flights else None

    @property
    def last_flight(self) -> Flight | None:
        """The latest flight."""
        return self.flights[-1] if self.flights else None


class TruthWatcher:
    """Sans-IO watcher of one vehicle (see the module docstring).

    Parameters
    ----------
    vehicle_sysid
        The autopilot's system id (ArduPilot's default SYSID_THISMAV is 1); 0 adopts the first
        autopilot heard.
    """

    def __init__(self, vehicle_sysid: int = 1) -> None:
        self._sysid = vehicle_sysid
        self._framer = Framer()
        self._mav = M.MAVLink(None, srcSystem=WATCHER_SYSID, srcComponent=WATCHER_COMPID)
        self._seen: set[int] = set()
        self._next_request_s = -math.inf
        self._connected = False
        self._heartbeats = 0
        self._autopilot: int | None = None
        self._mode: int | None = None
        self._armed = False
        self._first_boot: float | None = None
        self._boot: float | None = None
        self._pos: tuple[float, float] | None = None
        self._rel: float | None = None
        self._landed_state: int | None = None
        self._flights: list[Flight] = []
        self._max_alt = 0.0
        self._max_gs = 0.0
        self._reboots = 0
        self._texts: list[tuple[float | None, int, str]] = []
        self._undecodable = 0

    # ------------------------------------------------------------------ io
    def connected(self, now_s: float) -> None:
        """The transport (re)connected: ask for every stream again."""
        self._connected = True
        self._seen.clear()
        self._next_request_s = now_s
        self._framer.reset()

    def disconnected(self) -> None:
        """The transport dropped (a SITL reboot closes its TCP ports)."""
        self._connected = False

    def outgoing(self, now_s: float) -> list[bytes]:
        """SET_MESSAGE_INTERVAL frames for the watched messages not seen yet (rate-limited)."""
        if now_s < self._next_request_s:
            return []
        self._next_request_s = now_s + REQUEST_EVERY_S
        out = []
        for msgid, hz in WATCHED_MESSAGES.items():
            if msgid in self._seen:
                continue
            msg = self._mav.command_long_encode(
                max(self._sysid, 1), 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                float(msgid), 1e6 / hz, 0, 0, 0, 0, 0,
            )  # fmt: skip
            out.append(bytes(msg.pack(self._mav)))
        return out

    def feed(self, data: bytes, now_s: float) -> None:
        """Bytes read from the vehicle's port at wall time ``now_s``; bad bytes are counted."""
        for frame in self._framer.feed(data):
            if frame.msgid not in MESSAGE_TYPES or frame.compid != 1:
                continue
            if self._sysid == 0 and frame.msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
                self._sysid = frame.sysid
            if frame.sysid != self._sysid:
                continue
            try:
                msg = decode_frame(frame.raw)
            except Exception:  # a frame the dialect cannot unpack: dropped and counted
                self._undecodable += 1
                continue
            self._on(frame.msgid, msg, now_s)

    # ------------------------------------------------------------------ state
    def _on(self, msgid: int, msg: Any, now_s: float) -> None:
        self._seen.add(msgid)
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            if msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                return
            self._heartbeats += 1
            self._autopilot = int(msg.autopilot)
            self._mode = int(msg.custom_mode)
            self._armed = bool(msg.base_mode & _ARMED)
        elif msgid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            boot = msg.time_boot_ms / 1000.0
            if self._boot is not None and boot < self._boot - 1.0:
                self._reboots += 1
                self._seen = {msgid}  # a reboot forgets the message intervals
            self._boot = boot
            if self._first_boot is None:
                self._first_boot = boot
            self._pos = (msg.lat / 1e7, msg.lon / 1e7)
            self._rel = msg.relative_alt / 1000.0
            self._max_alt = max(self._max_alt, self._rel)
            self._max_gs = max(self._max_gs, math.hypot(msg.vx, msg.vy) / 100.0)
            self._update_flight(now_s)  # on the position sample: it carries the vehicle time
        elif msgid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            self._landed_state = int(msg.landed_state)
        elif msgid == M.MAVLINK_MSG_ID_STATUSTEXT and len(self._texts) < MAX_TEXTS:
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("latin-1")
            self._texts.append((self._boot, int(msg.severity), text.rstrip("\x00")))

    def _update_flight(self, now_s: float) -> None:
        if self._boot is None or self._rel is None or self._pos is None:
            return
        last = self._flights[-1] if self._flights else None
        in_air = last is not None and last.landed_boot_s is None
        if not in_air:
            if self._armed and self._rel >= DEPART_ALT_M:
                self._flights.append(Flight(self._boot, now_s))
                return
            if last is not None and last.landed_boot_s is not None:  # resting: where it is now
                self._flights[-1] = _with_position(last, self._pos)
            return
        assert last is not None
        down = self._landed_state == _ON_GROUND or (not self._armed and self._rel < LANDED_ALT_M)
        if down and self._rel < LANDED_ALT_M:
            self._flights[-1] = _with_position(
                Flight(last.departure_boot_s, last.departure_wall_s, self._boot, now_s), self._pos
            )

    def truth(self) -> Truth:
        """The record so far."""
        return Truth(
            connected=self._connected,
            heartbeats=self._heartbeats,
            autopilot=self._autopilot,
            mode=self._mode,
            armed=self._armed,
            first_boot_s=self._first_boot,
            last_boot_s=self._boot,
            lat_deg=None if self._pos is None else self._pos[0],
            lon_deg=None if self._pos is None else self._pos[1],
            rel_alt_m=self._rel,
            landed_state=self._landed_state,
            flights=tuple(self._flights),
            max_rel_alt_m=self._max_alt,
            max_ground_speed_m_s=self._max_gs,
            reboots=self._reboots,
            texts=tuple(self._texts),
            bad_bytes=self._framer.bad_bytes,
            undecodable=self._undecodable,
        )


def _with_position(f: Flight, pos: tuple[float, float]) -> Flight:
    return Flight(
        f.departure_boot_s, f.departure_wall_s, f.landed_boot_s, f.landed_wall_s, pos[0], pos[1]
    )
