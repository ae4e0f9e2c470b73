"""Telemetry of the mock vehicle: the message builders and the per-message stream schedule.

Each builder ``f(v)`` emits one message about vehicle ``v`` now (``PRODUCERS`` maps message ids
to them). :class:`Streams` holds each message's interval (``MAV_CMD_SET_MESSAGE_INTERVAL``) and
when it is next due; :func:`tick` emits what is due at the vehicle's current time.

Examples
--------
>>> s = Streams(start_s=0.0)
>>> s.set_interval_us(M.MAVLINK_MSG_ID_HEARTBEAT, 500_000.0, now_s=0.0)
True
>>> s.intervals_s[M.MAVLINK_MSG_ID_HEARTBEAT]
0.5
>>> s.set_interval_us(M.MAVLINK_MSG_ID_HEARTBEAT, -1.0, now_s=0.0)
True
>>> M.MAVLINK_MSG_ID_HEARTBEAT in s.next_due_s
False
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from companion.core.energy import G_M_S2, power_w
from sitl_mock import health, missions, signature
from sitl_mock.common import (
    GROUND_AMSL_M,
    HOVER_AIRSPEED_M_S,
    PHYSICS_DT_S,
    M,
    Phase,
    clamp_int,
    lat_e7,
    lon_e7,
    mm_i32,
)
from sitl_mock.modes import Autopilot

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

# Default telemetry intervals (s); 0 = only on request.
DEFAULT_INTERVALS_S: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.2,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.2,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 0.1,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: 0.5,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 0.5,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.0,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
}

_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
_EARTH_MAG_NED_GAUSS = (0.20, -0.04, 0.45)  # about New York


ARDUPILOT_ONLY = frozenset({M.MAVLINK_MSG_ID_EKF_STATUS_REPORT})
"""Messages of ArduPilot's dialect that the PX4 flavour neither streams nor sends on request."""


def default_intervals(autopilot: Autopilot) -> dict[int, float]:
    """Default stream intervals of an autopilot (s; 0 = only on request)."""
    if autopilot is Autopilot.ARDUPILOT:
        return dict(DEFAULT_INTERVALS_S)
    return {m: iv for m, iv in DEFAULT_INTERVALS_S.items() if m not in ARDUPILOT_ONLY}


def produces(v: Vehicle, mid: int) -> bool:
    """Whether vehicle ``v`` sends message ``mid`` (streamed or on request)."""
    return mid in PRODUCERS and not (v.autopilot is Autopilot.PX4 and mid in ARDUPILOT_ONLY)


class Streams:
    """Each message's telemetry interval and the simulated time it is next due."""

    def __init__(self, start_s: float, defaults: dict[int, float] | None = None) -> None:
        self.defaults = dict(DEFAULT_INTERVALS_S if defaults is None else defaults)
        self.intervals_s = dict(self.defaults)
        self.next_due_s = {mid: start_s for mid, iv in self.intervals_s.items() if iv > 0.0}
        self.min_due_s = start_s

    def next_s(self) -> float | None:
        """When the next stream message is due (None: no stream is on)."""
        return self.min_due_s if self.next_due_s else None

    def set_interval_us(self, mid: int, us: float, now_s: float) -> bool:
        """Apply SET_MESSAGE_INTERVAL's ``us`` (-1 off, 0 default); False: out of range."""
        if us == -1.0:
            self.intervals_s[mid] = 0.0
            self.next_due_s.pop(mid, None)
            return True
        if us == 0.0:
            iv = self.defaults.get(mid, 0.0)
        elif 1.0 <= us <= 100e6:
            iv = max(PHYSICS_DT_S, us / 1e6)
        else:
            return False
        self.intervals_s[mid] = iv
        if iv > 0.0:
            self.next_due_s[mid] = now_s + iv
            self.min_due_s = min(self.min_due_s, now_s + iv)
        else:
            self.next_due_s.pop(mid, None)
        return True


def tick(v: Vehicle) -> None:
    """Emit the stream messages due at the vehicle's current time."""
    t = v._t
    s = v.streams
    if t + 1e-9 >= s.min_due_s:
        for mid, due in list(s.next_due_s.items()):
            if due <= t + 1e-9:
                send_message(v, mid)
                iv = s.intervals_s[mid]
                nxt = due + iv
                s.next_due_s[mid] = nxt if nxt > t else t + iv
        s.min_due_s = min(s.next_due_s.values(), default=math.inf)


def send_message(v: Vehicle, mid: int) -> bool:
    """Emit message ``mid`` now; False if the vehicle does not produce it."""
    fn = PRODUCERS.get(mid)
    if fn is None:
        return False
    fn(v)
    return True


def battery_status(v: Vehicle) -> None:
    b = v.battery
    cells = 4
    cell_mv = clamp_int(b.voltage_v * 1000.0 / cells, 0, 65534)
    voltages = [cell_mv] * cells + [65535] * 6
    if v.hard_failed or b.empty:
        charge_state = M.MAV_BATTERY_CHARGE_STATE_EMERGENCY
    elif b.remaining_pct < 10.0:
        charge_state = M.MAV_BATTERY_CHARGE_STATE_CRITICAL
    elif b.remaining_pct < 20.0:
        charge_state = M.MAV_BATTERY_CHARGE_STATE_LOW
    elif b.power_w < 0.0:
        charge_state = M.MAV_BATTERY_CHARGE_STATE_CHARGING
    else:
        charge_state = M.MAV_BATTERY_CHARGE_STATE_OK
    remaining_s = 0
    if b.power_w > 0.0:
        remaining_s = clamp_int(b.energy_j / b.power_w, 0, 2**31 - 1)
    current_a = b.current_a
    ripple = signature.current_ripple(v.spec.soft_failure, v._t) if v.in_air else 0.0
    if ripple > 0.0:  # motor-current ripple of a wearing motor (the energy is not touched)
        current_a *= 1.0 + v.rng.gauss(0.0, ripple)
    v._emit(
        M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            2500,
            voltages,
            clamp_int(current_a * 100.0, -32768, 32767),
            clamp_int(b.consumed_mah, 0, 2**31 - 1),
            clamp_int(b.consumed_j / 100.0, 0, 2**31 - 1),
            clamp_int(b.remaining_pct, 0, 100),
            remaining_s,
            charge_state,
            [0, 0, 0, 0],
            0,
            0,
        )
    )


def measured_airspeed(v: Vehicle) -> float:
    air = v.pm.airspeed_m_s
    if v.soft is not None and v.soft.airspeed_error_m_s > 0.0 and v.in_air:
        air += v.soft.airspeed_error_m_s * (0.5 + 0.5 * math.sin(2.0 * math.pi * v._t / 5.0))
        air += v.rng.gauss(0.0, 0.2 * v.soft.airspeed_error_m_s)
    return max(0.0, air)


def vfr_hud(v: Vehicle) -> None:
    pm = v.pm
    hdg = clamp_int(math.degrees(v._yaw_rad) % 360.0, 0, 359)
    throttle = 0
    if v.in_air and v.phase is not Phase.FALLING:
        hover = power_w(v.profile, HOVER_AIRSPEED_M_S, v.payload_kg)
        throttle = clamp_int(50.0 * v.battery.power_w / max(hover, 1.0), 0, 100)
    v._emit(
        M.MAVLink_vfr_hud_message(
            measured_airspeed(v),
            pm.ground_speed_m_s,
            hdg,
            throttle,
            GROUND_AMSL_M + pm.up_m,
            pm.vu_m_s,
        )
    )


def attitude(v: Vehicle) -> None:
    r, p, y = v._att
    rr, pr, yr = v._att_rate
    v._emit(M.MAVLink_attitude_message(v._boot_ms(), r, p, y, rr, pr, yr))


def global_position_int(v: Vehicle) -> None:
    lat, lon = v._latlon()
    pm = v.pm
    v._emit(
        M.MAVLink_global_position_int_message(
            v._boot_ms(),
            lat_e7(lat),
            lon_e7(lon),
            mm_i32(GROUND_AMSL_M + pm.up_m),
            mm_i32(pm.up_m),
            clamp_int(pm.vn_m_s * 100.0, -32768, 32767),
            clamp_int(pm.ve_m_s * 100.0, -32768, 32767),
            clamp_int(-pm.vu_m_s * 100.0, -32768, 32767),
            clamp_int(math.degrees(v._yaw_rad) % 360.0 * 100.0, 0, 35999),
        )
    )


def local_position_ned(v: Vehicle) -> None:
    pm = v.pm
    on, oe = v._xtrack_offset
    v._emit(
        M.MAVLink_local_position_ned_message(
            v._boot_ms(),
            pm.north_m + on,
            pm.east_m + oe,
            -pm.up_m,
            pm.vn_m_s,
            pm.ve_m_s,
            -pm.vu_m_s,
        )
    )


def pressure_hpa(v: Vehicle) -> tuple[float, float]:
    h = GROUND_AMSL_M + v.pm.up_m
    p = 1013.25 * (1.0 - 2.25577e-5 * h) ** 5.25588
    temp_c = 15.0 - 0.0065 * h
    return p, temp_c


def imu_noise(v: Vehicle) -> float:
    return 1.0 if v.soft is None else max(1.0, v.soft.imu_noise_scale)


def highres_imu(v: Vehicle) -> None:
    pm = v.pm
    r, p, y = v._att
    k = imu_noise(v)
    g = v.rng.gauss
    # Specific force in NED (acceleration minus gravity), rotated into the body frame.
    fn, fe, fd = pm.an_m_s2, pm.ae_m_s2, -pm.au_m_s2 - G_M_S2
    if not v.in_air:
        fn, fe, fd = 0.0, 0.0, -G_M_S2
    body = _ned_to_body((fn, fe, fd), r, p, y)
    mag = _ned_to_body(_EARTH_MAG_NED_GAUSS, r, p, y)
    rr, pr, yr = v._att_rate
    press, temp = pressure_hpa(v)
    sa, sg, sm = 0.05 * k, 0.004 * k, 0.003 * k
    if v.in_air:  # the precursor of a scenario soft failure: a worn motor vibrates
        wear = v.spec.soft_failure
        f = signature.noise_factor(wear, v._t)
        sa, sg = sa * f, sg * f
        off = signature.vibration_offset_m_s2(wear, v._t)
        body = (body[0] + off[0], body[1] + off[1], body[2] + off[2])
    v._emit(
        M.MAVLink_highres_imu_message(
            v._unix_us(),
            body[0] + g(0.0, sa),
            body[1] + g(0.0, sa),
            body[2] + g(0.0, sa),
            rr + g(0.0, sg),
            pr + g(0.0, sg),
            yr + g(0.0, sg),
            mag[0] + g(0.0, sm),
            mag[1] + g(0.0, sm),
            mag[2] + g(0.0, sm),
            press + g(0.0, 0.01),
            0.5 * 1.225 * measured_airspeed(v) ** 2 / 100.0,
            GROUND_AMSL_M + pm.up_m + g(0.0, 0.1),
            temp + g(0.0, 0.05),
            0x1FFF,
            0,
        )
    )


def scaled_pressure(v: Vehicle) -> None:
    press, temp = pressure_hpa(v)
    v._emit(
        M.MAVLink_scaled_pressure_message(
            v._boot_ms(),
            press + v.rng.gauss(0.0, 0.01),
            0.5 * 1.225 * measured_airspeed(v) ** 2 / 100.0,
            clamp_int(temp * 100.0, -32768, 32767),
            0,
        )
    )


def nav_controller_output(v: Vehicle) -> None:
    pm = v.pm
    dn = pm.target_north_m - pm.north_m
    de = pm.target_east_m - pm.east_m
    bearing = math.degrees(math.atan2(de, dn)) if math.hypot(dn, de) > 0.1 else 0.0
    # Cross-track error: offset from the straight line start -> target, plus the wobble.
    sn, se = v._track_start
    ln, le = pm.target_north_m - sn, pm.target_east_m - se
    length = math.hypot(ln, le)
    xtrack = 0.0
    if length > 1.0:
        xtrack = ((pm.north_m - sn) * le - (pm.east_m - se) * ln) / length
    on, oe = v._xtrack_offset
    if on or oe:
        xtrack += math.hypot(on, oe) * (1.0 if math.sin(2 * math.pi * v._t / 8.0) >= 0 else -1.0)
    aspd_error = 0.0
    if v.in_air and pm.horizontal_distance_m > 1.0:
        aspd_error = pm.speed_m_s - measured_airspeed(v)
    r, p, _ = v._att
    v._emit(
        M.MAVLink_nav_controller_output_message(
            math.degrees(r),
            math.degrees(p),
            clamp_int(bearing, -180, 360),
            clamp_int(bearing, -180, 360),
            clamp_int(pm.horizontal_distance_m, 0, 65535),
            pm.target_up_m - pm.up_m if v.in_air else 0.0,
            aspd_error,
            xtrack,
        )
    )


def extended_sys_state(v: Vehicle) -> None:
    if v.phase is Phase.TAKEOFF:
        landed = M.MAV_LANDED_STATE_TAKEOFF
    elif v.phase in (Phase.LANDING, Phase.FALLING):
        landed = M.MAV_LANDED_STATE_LANDING
    elif v.phase is Phase.AIRBORNE:
        landed = M.MAV_LANDED_STATE_IN_AIR
    else:
        landed = M.MAV_LANDED_STATE_ON_GROUND
    v._emit(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, landed))


def home_position(v: Vehicle) -> None:
    v._emit(
        M.MAVLink_home_position_message(
            lat_e7(v.home_lat_deg),
            lon_e7(v.home_lon_deg),
            int(GROUND_AMSL_M * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            v._unix_us(),
        )
    )


def autopilot_version(v: Vehicle) -> None:
    if v.autopilot is Autopilot.ARDUPILOT:
        sw = (4 << 24) | (5 << 16) | (7 << 8) | 255  # 4.5.7 official
    else:
        sw = (1 << 24) | (15 << 16) | (0 << 8) | 255  # 1.15.0
    encoding = (
        M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        if v.autopilot is Autopilot.ARDUPILOT
        else M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    )  # how PARAM_VALUE carries integers (sitl_mock.params); MAVSDK's param plugin reads it
    v._emit(
        M.MAVLink_autopilot_version_message(
            _CAPABILITIES | encoding,
            sw,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x5E17_0000 + v.sysid,
            [0] * 18,
        )
    )


def system_time(v: Vehicle) -> None:
    v._emit(M.MAVLink_system_time_message(v._unix_us(), v._boot_ms()))


PRODUCERS: dict[int, Callable[[Vehicle], None]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: health.heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: health.sys_status,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: nav_controller_output,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: health.gps_raw_int,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: health.ekf_status_report,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: missions.mission_current,
}


def _ned_to_body(
    v: tuple[float, float, float], roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """Rotate a NED vector into the body frame (ZYX Euler angles)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    x, y, z = v
    # R_bn = R_x(roll)^T R_y(pitch)^T R_z(yaw)^T
    x1 = cy * x + sy * y
    y1 = -sy * x + cy * y
    z1 = z
    x2 = cp * x1 - sp * z1
    z2 = sp * x1 + cp * z1
    y3 = cr * y1 + sr * z2
    z3 = -sr * y1 + cr * z2
    return x2, y3, z3
