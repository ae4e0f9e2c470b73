"""COMMAND_LONG / COMMAND_INT handling of the mock vehicle, and guided position targets.

:func:`command` answers every command with one COMMAND_ACK; a retry (``confirmation > 0``) of the
last command from the same sender with the same parameters is not executed again, it gets the
first answer. ``COMMANDS`` maps MAV_CMD ids to handlers ``f(v, cmd) -> (MAV_RESULT, after)``;
``after`` runs once the ACK is queued (so a requested message follows its ACK).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

from sitl_mock import flight, missions, nan_rules, prearm, reboot, telemetry
from sitl_mock.common import (
    INT32_MAX,
    MAX_ALT_M,
    MAX_TARGET_DISTANCE_M,
    M,
    Phase,
    alt_rel,
    finite,
)
from sitl_mock.dynamics import Limits
from sitl_mock.modes import Autopilot, Behaviour, behaviour_of
from sitl_mock.scenario import SoftFailureSpec

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

log = logging.getLogger("sitl_mock.vehicle")

INJECTED_MULTIPLIER = {M.FAILURE_UNIT_SYSTEM_BATTERY: 2.0, M.FAILURE_UNIT_SYSTEM_MOTOR: 1.5}
"""Consumption multiplier of a soft failure injected with MAV_CMD_INJECT_FAILURE."""


@dataclass(frozen=True)
class Cmd:
    """One received command, COMMAND_LONG or COMMAND_INT."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    """``None`` for COMMAND_LONG; the frame for COMMAND_INT (x, y in params[4:6] as 1e7 int)."""
    confirmation: int
    src: tuple[int, int]


Result = tuple[int, Callable[[], None] | None]
"""A command handler's MAV_RESULT and an optional action to run after the ACK is queued."""


def on_command_long(v: Vehicle, m: Any) -> None:
    p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
    src = (m.get_srcSystem(), m.get_srcComponent())
    command(v, Cmd(m.command, p, None, m.confirmation, src))


def on_command_int(v: Vehicle, m: Any) -> None:
    p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
    src = (m.get_srcSystem(), m.get_srcComponent())
    command(v, Cmd(m.command, p, m.frame, 0, src))


def ack(v: Vehicle, cmd: Cmd, result: int) -> None:
    v._emit(M.MAVLink_command_ack_message(cmd.command, result, 0, 0, cmd.src[0], cmd.src[1]))


def command(v: Vehicle, cmd: Cmd) -> None:
    last = v._last_cmd.get(cmd.src)
    if (
        last is not None
        and cmd.confirmation > 0
        and last[0] == cmd.command
        and _same(last[1], cmd.params)
    ):
        ack(v, cmd, last[2])  # a retry of a command already executed: same answer
        return
    handler = COMMANDS.get(cmd.command)
    bad = None
    if v.strict and handler is not None:
        ardupilot = v.autopilot is Autopilot.ARDUPILOT
        bad = nan_rules.bad_nan_param(ardupilot, cmd.frame, cmd.command, cmd.params)
    if bad is not None:
        result, after = malformed(v, cmd, f"NaN in param{bad}")
    elif handler is None:
        v._count("unsupported_command", f"command {cmd.command}")
        result = M.MAV_RESULT_UNSUPPORTED
        after = None
    else:
        result, after = handler(v, cmd)
        if result == M.MAV_RESULT_DENIED:
            log.debug("vehicle %d: command %d denied", v.sysid, cmd.command)
    v._last_cmd[cmd.src] = (cmd.command, cmd.params, result)
    ack(v, cmd, result)
    if after is not None:
        after()


def malformed(v: Vehicle, cmd: Cmd, what: str) -> tuple[int, None]:
    v._count("malformed", f"command {cmd.command}: {what}")
    return M.MAV_RESULT_DENIED, None


def cmd_arm(v: Vehicle, cmd: Cmd) -> Result:
    p1, p2 = cmd.params[0], cmd.params[1]
    if not finite(p1) or p1 not in (0.0, 1.0):
        return malformed(v, cmd, f"arm param1 {p1!r}")
    force = finite(p2) and int(p2) in (21196, 2989)
    if p1 == 1.0:
        if v.hard_failed or v.battery.empty:
            return M.MAV_RESULT_FAILED, None
        if not v.armed:
            refused = prearm.arm_refusal(v, force)
            if refused is not None:
                return refused, None
            v.armed = True
            v.landed_at_s = None  # auto-disarm applies after a landing ...
            v.armed_at_s = v._t if not v.in_air else None  # ... or without a takeoff
        return M.MAV_RESULT_ACCEPTED, None
    if v.in_air and v.phase is not Phase.FALLING:
        if not force:
            return M.MAV_RESULT_DENIED, None
        v.armed = False
        flight.hard_failure(v, "disarmed in flight")
        return M.MAV_RESULT_ACCEPTED, None
    v.armed = False
    return M.MAV_RESULT_ACCEPTED, None


def cmd_set_mode(v: Vehicle, cmd: Cmd) -> Result:
    p1, p2, p3 = cmd.params[0], cmd.params[1], cmd.params[2]
    if not finite(p1, p2):
        return malformed(v, cmd, "mode params")
    if not int(p1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return M.MAV_RESULT_DENIED, None
    if v.autopilot is Autopilot.ARDUPILOT:
        mode = int(p2)
    else:
        sub = int(p3) if finite(p3) else 0
        mode = (int(p2) << 16) | (sub << 24)
    behaviour = behaviour_of(v.autopilot, mode)
    if behaviour is None:
        return M.MAV_RESULT_DENIED, None
    if v.hard_failed:
        return M.MAV_RESULT_TEMPORARILY_REJECTED, None
    if behaviour is Behaviour.TAKEOFF and not v.in_air:
        if not v.armed:
            return M.MAV_RESULT_DENIED, None
        v.custom_mode = mode
        v.behaviour = behaviour
        flight.takeoff(v, v.params.takeoff_alt_m())
        return M.MAV_RESULT_ACCEPTED, None
    if behaviour is Behaviour.MISSION and missions.auto_refused(v):
        return M.MAV_RESULT_FAILED, None
    if (
        v.strict
        and v.armed
        and v.autopilot is Autopilot.ARDUPILOT
        and prearm.needs_position(v, mode)
        and not v.readiness.ready(v.since_boot_s)
    ):
        return M.MAV_RESULT_FAILED, None  # armed, no position yet: the mode change fails
    v.custom_mode = mode
    flight.enter(v, behaviour)
    return M.MAV_RESULT_ACCEPTED, None


AP_GUIDED = 4
"""ArduCopter's GUIDED ``custom_mode``."""
AP_USER_TAKEOFF_MODES = frozenset({AP_GUIDED, 5, 16})
"""ArduCopter modes with a user takeoff that navigates: GUIDED, LOITER, POSHOLD
(``Mode::has_user_takeoff(must_navigate)``; NAV_TAKEOFF's param3 = 0 asks for navigation)."""


def cmd_takeoff(v: Vehicle, cmd: Cmd) -> Result:
    """NAV_TAKEOFF; strict ArduPilot: only in a mode with a user takeoff, else FAILED.

    ArduCopter's ``Mode::do_user_takeoff`` returns false (MAV_RESULT_FAILED) when disarmed,
    not landed, in a mode without user takeoff (STABILIZE, AUTO, LAND, RTL...) or when the
    altitude is not above the vehicle; it sends no STATUSTEXT for it (ArduCopter 4.0 source).
    """
    z = cmd.params[6]
    if v.hard_failed:
        return M.MAV_RESULT_FAILED, None
    if not v.armed:
        return M.MAV_RESULT_FAILED, None
    ap = v.autopilot is Autopilot.ARDUPILOT
    if ap and v.strict and not v.in_air and v.custom_mode not in AP_USER_TAKEOFF_MODES:
        return M.MAV_RESULT_FAILED, None
    if v.in_air:
        return (
            M.MAV_RESULT_FAILED if v.phase is not Phase.TAKEOFF else M.MAV_RESULT_ACCEPTED,
            None,
        )
    if finite(z):
        rel = alt_rel(z, cmd.frame, v.autopilot is Autopilot.ARDUPILOT)
        if rel is None:
            return M.MAV_RESULT_DENIED, None
    else:
        rel = v.params.takeoff_alt_m()
    if not 0.5 <= rel <= MAX_ALT_M:
        return M.MAV_RESULT_DENIED, None
    keep_mode = ap and v.behaviour is Behaviour.MISSION
    if ap and v.strict:
        keep_mode = v.custom_mode != AP_GUIDED  # LOITER / POSHOLD climb in their own mode
    if not keep_mode:
        flight.set_behaviour(v, Behaviour.TAKEOFF)
    flight.takeoff(v, rel)
    return M.MAV_RESULT_ACCEPTED, None


def target_latlon(v: Vehicle, cmd: Cmd) -> tuple[float, float] | str | None:
    """Lat/lon of a command (params 5, 6); None: keep current; 'bad': out of range."""
    x, y = cmd.params[4], cmd.params[5]
    if cmd.frame is not None:
        if (x == 0 and y == 0) or x == INT32_MAX or y == INT32_MAX:
            return None  # 0/0 or INT32_MAX: stay where you are
        lat, lon = x / 1e7, y / 1e7
    else:
        if not finite(x, y) or (x == 0.0 and y == 0.0):
            return None
        lat, lon = x, y
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return "bad"
    n, e = v._local(lat, lon)
    if math.hypot(n, e) > MAX_TARGET_DISTANCE_M:
        return "bad"
    return lat, lon


def cmd_reposition(v: Vehicle, cmd: Cmd) -> Result:
    """DO_REPOSITION (COMMAND_INT or COMMAND_LONG).

    With ``reposition_supported`` False it is UNSUPPORTED (ArduCopter 4.0 and older). Strict
    ArduPilot: outside GUIDED it needs param2's MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, else
    DENIED (``GCS_MAVLINK_Copter::handle_command_int_do_reposition``).
    """
    if not v.config.reposition_supported:
        return M.MAV_RESULT_UNSUPPORTED, None
    speed, z = cmd.params[0], cmd.params[6]
    if v.strict and v.autopilot is Autopilot.ARDUPILOT and v.custom_mode != AP_GUIDED:
        flags = cmd.params[1]
        if not (finite(flags) and int(flags) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE):
            return M.MAV_RESULT_DENIED, None
    target = target_latlon(v, cmd)
    if target == "bad":
        return M.MAV_RESULT_DENIED, None
    if (
        finite(speed)
        and speed not in (-1.0, -2.0)
        and speed != 0.0
        and not flight.speed_ok(v, speed)
    ):
        return M.MAV_RESULT_DENIED, None
    rel = v.pm.target_up_m if v.in_air else v.pm.up_m
    if finite(z):
        r = alt_rel(z, cmd.frame, False)
        if r is None:
            return M.MAV_RESULT_DENIED, None
        rel = r
    if not 0.5 <= rel <= MAX_ALT_M:
        return M.MAV_RESULT_DENIED, None
    if v.hard_failed or not v.in_air:
        return M.MAV_RESULT_FAILED, None
    if isinstance(target, tuple):
        n, e = v._local(*target)
    else:
        n, e = v.pm.target_north_m, v.pm.target_east_m
    flight.fly_to(v, n, e, rel)
    if finite(speed) and speed > 0.0:
        v.pm.set_speed(speed)
    flight.set_behaviour(v, Behaviour.GUIDED)
    return M.MAV_RESULT_ACCEPTED, None


def cmd_change_speed(v: Vehicle, cmd: Cmd) -> Result:
    kind, speed = cmd.params[0], cmd.params[1]
    if not finite(kind) or int(kind) not in (0, 1, 2, 3) or kind != int(kind):
        return malformed(v, cmd, f"speed type {kind!r}")
    if not finite(speed) or speed in (-1.0,):
        return M.MAV_RESULT_ACCEPTED, None  # unchanged
    k = int(kind)
    if speed == -2.0:
        if k in (0, 1):
            v.pm.set_speed(v.params.cruise_m_s())
        else:
            v.pm.vertical_rate_m_s = None
        return M.MAV_RESULT_ACCEPTED, None
    if k in (0, 1):
        if not flight.speed_ok(v, speed):
            return M.MAV_RESULT_DENIED, None
        v.pm.set_speed(speed, airspeed=(k == 0))
    else:
        if not 0.1 <= speed <= 10.0:
            return M.MAV_RESULT_DENIED, None
        lim = v.pm.limits
        v.pm.limits = Limits(
            max_speed_m_s=lim.max_speed_m_s,
            max_accel_m_s2=lim.max_accel_m_s2,
            climb_rate_m_s=speed if k == 2 else lim.climb_rate_m_s,
            descent_rate_m_s=speed if k == 3 else lim.descent_rate_m_s,
            land_rate_m_s=lim.land_rate_m_s,
            land_slow_alt_m=lim.land_slow_alt_m,
            max_vert_accel_m_s2=lim.max_vert_accel_m_s2,
        )
    return M.MAV_RESULT_ACCEPTED, None


def cmd_land(v: Vehicle, cmd: Cmd) -> Result:
    """NAV_LAND; strict ArduPilot ignores its lat/lon and lands where it is (ArduCopter 4.0
    switches to LAND mode; the real SITL landed 40 m from a point 40 m away)."""
    ignore_target = v.strict and v.autopilot is Autopilot.ARDUPILOT
    target = None if ignore_target else target_latlon(v, cmd)
    if target == "bad":
        return M.MAV_RESULT_DENIED, None
    if v.hard_failed:
        return M.MAV_RESULT_FAILED, None
    if not v.in_air:
        return M.MAV_RESULT_ACCEPTED, None
    flight.set_behaviour(v, Behaviour.LAND)
    flight.start_landing(v, v._local(*target) if isinstance(target, tuple) else None)
    return M.MAV_RESULT_ACCEPTED, None


def cmd_rtl(v: Vehicle, cmd: Cmd) -> Result:
    if v.hard_failed or not v.in_air:
        return M.MAV_RESULT_FAILED, None
    flight.set_behaviour(v, Behaviour.RTL)
    flight.enter(v, Behaviour.RTL)
    return M.MAV_RESULT_ACCEPTED, None


def cmd_request_message(v: Vehicle, cmd: Cmd) -> Result:
    mid = cmd.params[0]
    if not finite(mid) or not telemetry.produces(v, int(mid)):
        return M.MAV_RESULT_DENIED, None
    msg_id = int(mid)

    def send() -> None:
        telemetry.send_message(v, msg_id)

    return M.MAV_RESULT_ACCEPTED, send


def cmd_capabilities(v: Vehicle, cmd: Cmd) -> Result:
    return M.MAV_RESULT_ACCEPTED, partial(telemetry.autopilot_version, v)


def cmd_get_home(v: Vehicle, cmd: Cmd) -> Result:
    return M.MAV_RESULT_ACCEPTED, partial(telemetry.home_position, v)


def cmd_message_interval(v: Vehicle, cmd: Cmd) -> Result:
    mid_f, us = cmd.params[0], cmd.params[1]
    if not finite(mid_f, us):
        return malformed(v, cmd, "interval params")
    mid = int(mid_f)
    if not telemetry.produces(v, mid):
        return M.MAV_RESULT_DENIED, None
    if not v.streams.set_interval_us(mid, us, v._t):
        return M.MAV_RESULT_DENIED, None
    return M.MAV_RESULT_ACCEPTED, None


def cmd_inject_failure(v: Vehicle, cmd: Cmd) -> Result:
    unit_f, kind_f = cmd.params[0], cmd.params[1]
    if not finite(unit_f, kind_f):
        return malformed(v, cmd, "failure params")
    unit, kind = int(unit_f), int(kind_f)
    if unit not in INJECTED_MULTIPLIER:
        return M.MAV_RESULT_UNSUPPORTED, None
    if kind == M.FAILURE_TYPE_OK:
        if v.soft is not None and v.soft_source == "inject":
            v.soft = None
            v.multiplier = 1.0
        return M.MAV_RESULT_ACCEPTED, None
    if kind == M.FAILURE_TYPE_OFF:
        if unit == M.FAILURE_UNIT_SYSTEM_BATTERY:
            v.battery.energy_j = 0.0
        flight.hard_failure(
            v, "battery off" if unit == M.FAILURE_UNIT_SYSTEM_BATTERY else "motor off"
        )
        return M.MAV_RESULT_ACCEPTED, None
    if kind in (
        M.FAILURE_TYPE_STUCK,
        M.FAILURE_TYPE_GARBAGE,
        M.FAILURE_TYPE_WRONG,
        M.FAILURE_TYPE_SLOW,
        M.FAILURE_TYPE_DELAYED,
        M.FAILURE_TYPE_INTERMITTENT,
    ):
        if v.soft is None:
            flight.begin_soft_failure(
                v, SoftFailureSpec(at_s=v._t, multiplier=INJECTED_MULTIPLIER[unit]), "inject"
            )
        return M.MAV_RESULT_ACCEPTED, None
    return M.MAV_RESULT_UNSUPPORTED, None


def cmd_mission_start(v: Vehicle, cmd: Cmd) -> Result:
    if not v.mission.items or v.hard_failed or not v.armed or missions.auto_refused(v):
        return M.MAV_RESULT_FAILED, None
    flight.set_behaviour(v, Behaviour.MISSION)
    first = cmd.params[0]
    if finite(first) and 0 < first < len(v.mission.items):
        v.mission.current = int(first)
    else:
        v.mission.current = 0
    missions.start_mission(v)
    return M.MAV_RESULT_ACCEPTED, None


def cmd_reboot(v: Vehicle, cmd: Cmd) -> Result:
    """PREFLIGHT_REBOOT_SHUTDOWN: ACK first, then the simulated autopilot restarts."""
    refused = reboot.refusal(v, cmd.params[0])
    if refused is not None:
        return refused, None
    return M.MAV_RESULT_ACCEPTED, partial(reboot.reboot, v)


COMMANDS: dict[int, Callable[[Vehicle, Cmd], Result]] = {
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: cmd_reboot,
    M.MAV_CMD_COMPONENT_ARM_DISARM: cmd_arm,
    M.MAV_CMD_DO_SET_MODE: cmd_set_mode,
    M.MAV_CMD_NAV_TAKEOFF: cmd_takeoff,
    M.MAV_CMD_DO_REPOSITION: cmd_reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: cmd_change_speed,
    M.MAV_CMD_NAV_LAND: cmd_land,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: cmd_rtl,
    M.MAV_CMD_REQUEST_MESSAGE: cmd_request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: cmd_capabilities,
    M.MAV_CMD_GET_HOME_POSITION: cmd_get_home,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: cmd_message_interval,
    M.MAV_CMD_INJECT_FAILURE: cmd_inject_failure,
    M.MAV_CMD_MISSION_START: cmd_mission_start,
}

# === other messages =========================================================================


def on_position_target(v: Vehicle, m: Any) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT (position only); strict ArduPilot: only in GUIDED
    (``GCS_MAVLINK_Copter::handle_message`` ignores it in other modes)."""
    if v.strict and v.autopilot is Autopilot.ARDUPILOT and v.custom_mode != AP_GUIDED:
        return
    if m.type_mask & 0b111:
        return  # position ignored: velocity/acceleration targets are not supported
    lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or not finite(m.alt):
        v._count("malformed", "position target out of range")
        return
    rel = alt_rel(m.alt, m.coordinate_frame, False)
    if rel is None or not 0.5 <= rel <= MAX_ALT_M:
        v._count("malformed", f"position target altitude/frame {m.alt}/{m.coordinate_frame}")
        return
    if not v.in_air or v.hard_failed:
        return
    n, e = v._local(lat, lon)
    if math.hypot(n, e) > MAX_TARGET_DISTANCE_M:
        v._count("malformed", "position target too far")
        return
    flight.fly_to(v, n, e, rel)
    if v.behaviour is not Behaviour.GUIDED:
        flight.set_behaviour(v, Behaviour.GUIDED)


def on_timesync(v: Vehicle, m: Any) -> None:
    if m.tc1 == 0:
        v._emit(M.MAVLink_timesync_message(v._unix_us() * 1000, m.ts1))


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))
