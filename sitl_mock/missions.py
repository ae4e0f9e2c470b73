"""The mock vehicle's mission protocol and mission execution.

Upload (MISSION_COUNT, then MISSION_REQUEST_INT / MISSION_ITEM_INT with retries on a simulated
timeout), download, clear and set-current; :func:`start_mission`, :func:`run_mission` (per physics
step) and :func:`begin_item` fly the stored items. Every function takes the vehicle explicitly.

Strict ArduPilot, as ArduCopter does (ArduPilot Mission Protocol docs: "ArduPilot uses the first
item as home"; ``AP_Mission``): item 0 is overwritten with home on upload (so it downloads as
home) and never flown, a mission starts at item 1, and switching to AUTO / MISSION_START armed
on the ground without a takeoff as the first navigation command fails with the CRITICAL text
"Auto: Missing Takeoff Cmd" (``ModeAuto::init``), as does AUTO with no item but home. PX4 takes
off by itself (to MIS_TAKEOFF_ALT) when a mission is started on the ground without a takeoff
item (PX4 Mission mode docs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sitl_mock import flight
from sitl_mock.common import (
    AMSL_FRAMES,
    GROUND_AMSL_M,
    RELATIVE_FRAMES,
    M,
    Phase,
    alt_rel,
    finite,
    lat_e7,
    lon_e7,
)
from sitl_mock.modes import Autopilot, Behaviour
from sitl_mock.routing import REPLY, Link

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle


@dataclass
class Mission:
    """The stored mission, its progress, and the state of an upload in progress."""

    items: list[Any] = field(default_factory=list)
    current: int = 0
    running: bool = False
    hold_until_s: float | None = None
    reached_sent: int = -1
    # upload state
    upload_count: int = 0
    upload_items: list[Any] = field(default_factory=list)
    upload_peer: tuple[int, int] = (0, 0)
    upload_link: Link | None = None
    """The link the upload came in on (requests and the final ack go there)."""
    upload_deadline_s: float | None = None
    upload_retries: int = 0
    auto_takeoff: bool = False
    """PX4 is climbing by itself before the first mission item."""


def mission_current(v: Vehicle) -> None:
    """Emit MISSION_CURRENT (also a telemetry stream)."""
    m = v.mission
    if not m.items:
        state = M.MISSION_STATE_NO_MISSION
    elif m.running:
        state = M.MISSION_STATE_ACTIVE
    elif m.current >= len(m.items):
        state = M.MISSION_STATE_COMPLETE
    else:
        state = M.MISSION_STATE_NOT_STARTED
    msg = M.MAVLink_mission_current_message(min(m.current, 65535), len(m.items), state, 0)
    v._emit(msg, to=None)


def check_upload_timeout(v: Vehicle) -> None:
    """Ask again for the awaited item (or give up) once the upload's retry deadline passed."""
    m = v.mission
    if m.upload_deadline_s is not None and v._t >= m.upload_deadline_s:
        upload_retry(v)


def mission_ack(
    v: Vehicle, peer: tuple[int, int], result: int, mission_type: int = 0, to: Link | None = REPLY
) -> None:
    v._emit(M.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type), to=to)


def on_mission_count(v: Vehicle, m: Any) -> None:
    peer = (m.get_srcSystem(), m.get_srcComponent())
    mtype = getattr(m, "mission_type", 0)
    if mtype != M.MAV_MISSION_TYPE_MISSION:
        mission_ack(v, peer, M.MAV_MISSION_UNSUPPORTED, mtype)
        return
    if m.count > 1000:
        mission_ack(v, peer, M.MAV_MISSION_NO_SPACE)
        return
    mi = v.mission
    if m.count == 0:
        mi.items = []
        mi.current = 0
        mi.running = False
        mi.upload_deadline_s = None
        mission_ack(v, peer, M.MAV_MISSION_ACCEPTED)
        return
    mi.upload_count = m.count
    mi.upload_items = []
    mi.upload_peer = peer
    mi.upload_link = v._link
    mi.upload_retries = 0
    request_item(v, 0)


def request_item(v: Vehicle, seq: int) -> None:
    mi = v.mission
    p = mi.upload_peer
    msg = M.MAVLink_mission_request_int_message(p[0], p[1], seq, M.MAV_MISSION_TYPE_MISSION)
    v._emit(msg, to=mi.upload_link)
    mi.upload_deadline_s = v._t + v.config.protocol_timeout_s


def upload_retry(v: Vehicle) -> None:
    mi = v.mission
    mi.upload_retries += 1
    if mi.upload_retries > 5:
        mi.upload_deadline_s = None
        mission_ack(v, mi.upload_peer, M.MAV_MISSION_OPERATION_CANCELLED, to=mi.upload_link)
        return
    request_item(v, len(mi.upload_items))


def on_mission_item(v: Vehicle, m: Any) -> None:
    mi = v.mission
    if mi.upload_deadline_s is None or getattr(m, "mission_type", 0) != 0:
        return
    if m.seq != len(mi.upload_items):
        request_item(v, len(mi.upload_items))
        return
    is_int = m.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM_INT
    lat = m.x / 1e7 if is_int else m.x
    lon = m.y / 1e7 if is_int else m.y
    nav = m.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_TAKEOFF)
    result = None
    if nav and m.frame not in RELATIVE_FRAMES | AMSL_FRAMES:
        result = M.MAV_MISSION_UNSUPPORTED_FRAME
    elif nav and not (finite(lat) and -90.0 <= lat <= 90.0):
        result = M.MAV_MISSION_INVALID_PARAM5_X
    elif nav and not (finite(lon) and -180.0 <= lon <= 180.0):
        result = M.MAV_MISSION_INVALID_PARAM6_Y
    if result is not None:
        mi.upload_deadline_s = None
        mission_ack(v, mi.upload_peer, result, to=mi.upload_link)
        return
    mi.upload_items.append(
        M.MAVLink_mission_item_int_message(
            v.sysid, 1, m.seq, m.frame, m.command, 0, m.autocontinue,
            m.param1, m.param2, m.param3, m.param4,
            lat_e7(lat),
            lon_e7(lon),
            m.z, 0,
        )
    )  # fmt: skip
    mi.upload_retries = 0
    if len(mi.upload_items) < mi.upload_count:
        request_item(v, len(mi.upload_items))
        return
    mi.items = mi.upload_items
    if strict_ardupilot(v):
        mi.items[0] = home_item(v)
    mi.upload_items = []
    mi.upload_deadline_s = None
    mi.current = 0
    mi.running = False
    mi.reached_sent = -1
    mission_ack(v, mi.upload_peer, M.MAV_MISSION_ACCEPTED, to=mi.upload_link)


def on_mission_request_list(v: Vehicle, m: Any) -> None:
    peer = (m.get_srcSystem(), m.get_srcComponent())
    mtype = getattr(m, "mission_type", 0)
    count = len(v.mission.items) if mtype == 0 else 0
    v._emit(M.MAVLink_mission_count_message(peer[0], peer[1], count, mtype))


def on_mission_request(v: Vehicle, m: Any) -> None:
    peer = (m.get_srcSystem(), m.get_srcComponent())
    items = v.mission.items
    if getattr(m, "mission_type", 0) != 0 or not 0 <= m.seq < len(items):
        mission_ack(v, peer, M.MAV_MISSION_INVALID_SEQUENCE, getattr(m, "mission_type", 0))
        return
    it = items[m.seq]
    v._emit(
        M.MAVLink_mission_item_int_message(
            peer[0], peer[1], it.seq, it.frame, it.command,
            int(m.seq == v.mission.current), it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0,
        )
    )  # fmt: skip


def on_mission_clear(v: Vehicle, m: Any) -> None:
    peer = (m.get_srcSystem(), m.get_srcComponent())
    v.mission.items = []
    v.mission.current = 0
    v.mission.running = False
    mission_ack(v, peer, M.MAV_MISSION_ACCEPTED, getattr(m, "mission_type", 0))


def on_mission_set_current(v: Vehicle, m: Any) -> None:
    if 0 <= m.seq < len(v.mission.items):
        v.mission.current = m.seq
        v.mission.hold_until_s = None
        mission_current(v)


MISSING_TAKEOFF = "Auto: Missing Takeoff Cmd"


def strict_ardupilot(v: Vehicle) -> bool:
    """The vehicle imitates ArduPilot's mission rules."""
    return v.strict and v.autopilot is Autopilot.ARDUPILOT


def home_item(v: Vehicle) -> Any:
    """ArduPilot's item 0: home, AMSL (MAV_FRAME_GLOBAL)."""
    return M.MAVLink_mission_item_int_message(
        v.sysid, 1, 0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
        lat_e7(v.home_lat_deg), lon_e7(v.home_lon_deg), GROUND_AMSL_M, 0,
    )  # fmt: skip


_NAV = {
    M.MAV_CMD_NAV_WAYPOINT,
    M.MAV_CMD_NAV_TAKEOFF,
    M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    M.MAV_CMD_NAV_LOITER_TIME,
    M.MAV_CMD_NAV_LOITER_UNLIM,
}


def starts_with_takeoff(v: Vehicle) -> bool:
    """The first navigation command after home is a takeoff (``starts_with_takeoff_cmd``)."""
    for it in v.mission.items[1:]:
        if it.command in _NAV:
            return bool(it.command == M.MAV_CMD_NAV_TAKEOFF)
    return False


def auto_refused(v: Vehicle) -> bool:
    """Strict ArduPilot refuses AUTO now (after saying why); always False on PX4."""
    if not strict_ardupilot(v):
        return False
    if len(v.mission.items) <= 1:
        return True  # only home: ModeAuto::init fails without a text
    if v.armed and not v.in_air and not starts_with_takeoff(v):
        v._status_text(M.MAV_SEVERITY_CRITICAL, MISSING_TAKEOFF)
        return True
    return False


def start_mission(v: Vehicle) -> None:
    mi = v.mission
    first = 1 if strict_ardupilot(v) else 0
    if mi.current >= len(mi.items) or mi.current < first:
        mi.current = first
    mi.running = True
    mi.hold_until_s = None
    mi.reached_sent = -1
    mi.auto_takeoff = False
    first_item = mi.items[mi.current] if mi.current < len(mi.items) else None
    if (
        v.autopilot is Autopilot.PX4
        and not v.in_air
        and first_item is not None
        and first_item.command != M.MAV_CMD_NAV_TAKEOFF
    ):
        mi.auto_takeoff = True  # PX4 climbs to MIS_TAKEOFF_ALT first
        flight.takeoff(v, v.params.takeoff_alt_m())
        return
    begin_item(v)


def mission_reached(v: Vehicle, seq: int) -> None:
    if v.mission.reached_sent != seq:
        v.mission.reached_sent = seq
        v._emit(M.MAVLink_mission_item_reached_message(seq), to=None)


def begin_item(v: Vehicle) -> None:
    mi = v.mission
    while mi.current < len(mi.items):
        it = mi.items[mi.current]
        if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
            speed = it.param2
            if finite(speed) and flight.speed_ok(v, speed) and int(it.param1) in (0, 1):
                v.pm.set_speed(speed, airspeed=int(it.param1) == 0)
            mi.current += 1
            continue
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            rel = alt_rel(it.z, it.frame, True) or v.params.takeoff_alt_m()
            if not v.in_air:
                flight.takeoff(v, max(0.5, rel))
            else:
                flight.fly_to(v, v.pm.north_m, v.pm.east_m, max(0.5, rel))
            return
        if it.command == M.MAV_CMD_NAV_WAYPOINT:
            n, e = item_ne(v, it)
            wp_rel = alt_rel(it.z, it.frame, True)
            flight.fly_to(v, n, e, wp_rel if wp_rel is not None and wp_rel > 0.5 else v.pm.up_m)
            return
        if it.command == M.MAV_CMD_NAV_LAND:
            flight.start_landing(v, item_ne(v, it) if it.x or it.y else None)
            return
        if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            v.rtl_stage = 0
            return
        v._count("unsupported_command", f"mission item command {it.command}")
        mi.current += 1
    mi.running = False
    if v.in_air:
        v.pm.hold_here()
        if v.autopilot is Autopilot.PX4:
            flight.set_behaviour(v, Behaviour.HOLD)


def item_ne(v: Vehicle, it: Any) -> tuple[float, float]:
    if it.x == 0 and it.y == 0:
        return v.pm.north_m, v.pm.east_m
    return v._local(it.x / 1e7, it.y / 1e7)


def run_mission(v: Vehicle) -> None:
    mi = v.mission
    if mi.auto_takeoff:
        if v.phase is Phase.AIRBORNE:
            mi.auto_takeoff = False
            begin_item(v)
        return
    if mi.current >= len(mi.items):
        mi.running = False
        return
    it = mi.items[mi.current]
    pm = v.pm
    done = False
    if it.command == M.MAV_CMD_NAV_TAKEOFF:
        done = v.phase is Phase.AIRBORNE
    elif it.command == M.MAV_CMD_NAV_WAYPOINT:
        radius = it.param2 if finite(it.param2) and it.param2 > 0 else 2.0
        d3 = math.hypot(pm.horizontal_distance_m, pm.target_up_m - pm.up_m)
        if d3 <= radius:
            if mi.hold_until_s is None:
                mission_reached(v, mi.current)
                hold = it.param1 if finite(it.param1) and it.param1 > 0 else 0.0
                mi.hold_until_s = v._t + hold
            done = v._t >= mi.hold_until_s
    elif it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        rtl_alt = v.params.rtl_alt_m()
        if v.rtl_stage == 0:
            pm.set_target(pm.north_m, pm.east_m, max(pm.up_m, rtl_alt))
            if pm.up_m >= rtl_alt - 0.5:
                v.rtl_stage = 1
        elif v.phase is not Phase.LANDING:
            pm.set_target(0.0, 0.0, max(pm.target_up_m, rtl_alt))
            if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                flight.start_landing(v, None)
        return
    else:
        return  # landing: completes at touchdown
    if done:
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            mission_reached(v, mi.current)
        mi.current += 1
        mi.hold_until_s = None
        begin_item(v)
