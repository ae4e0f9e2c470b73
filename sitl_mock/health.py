"""The mock vehicle's health telemetry: HEARTBEAT, SYS_STATUS, GPS_RAW_INT, EKF_STATUS_REPORT.

What they say during boot follows :class:`sitl_mock.readiness.Readiness`:

* HEARTBEAT ``system_status``: ArduCopter's ``GCS_MAVLINK_Copter::vehicle_system_status``
  reports CRITICAL when a failsafe triggered, STANDBY while landed (armed or not: it tests
  ``land_complete``) and ACTIVE in the air. PX4's heartbeat stream reports BOOT while commander
  initialises (arming state INIT; the mock: the first second), STANDBY when disarmed, ACTIVE
  when armed, CRITICAL/EMERGENCY on failsafes.
* SYS_STATUS: the GPS (``MAV_SYS_STATUS_SENSOR_GPS``) is present and enabled but unhealthy
  until the fix; the AHRS until the EKF has an attitude; ``MAV_SYS_STATUS_PREARM_CHECK``
  (present and enabled) is healthy only once the pre-arm checks pass, as ArduPilot 4.x
  (``GCS_MAVLINK::send_sys_status``, ``AP_Arming::update``) and PX4 1.14 report it.
* GPS_RAW_INT and EKF_STATUS_REPORT (ArduPilot only; ardupilotmega.xml): see
  :mod:`sitl_mock.readiness`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from sitl_mock.common import GROUND_AMSL_M, M, clamp_int, lat_e7, lon_e7, mm_i32
from sitl_mock.modes import Autopilot, Behaviour

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)
"""Present and enabled on the mock copter."""
PX4_BOOT_S = 1.0
"""PX4 reports MAV_STATE_BOOT this long after (re)boot."""
UNKNOWN_U16 = 65535


def system_status(v: Vehicle) -> int:
    """HEARTBEAT ``system_status`` as the imitated stack reports it."""
    if v.hard_failed:
        return int(M.MAV_STATE_EMERGENCY)
    if v.battery.remaining_pct < 10.0 and v.in_air:
        return int(M.MAV_STATE_CRITICAL)
    if v.autopilot is Autopilot.ARDUPILOT:
        return int(M.MAV_STATE_ACTIVE if v.in_air else M.MAV_STATE_STANDBY)
    if v.strict and v.since_boot_s < PX4_BOOT_S and not v.armed:
        return int(M.MAV_STATE_BOOT)
    return int(M.MAV_STATE_ACTIVE if v.armed or v.in_air else M.MAV_STATE_STANDBY)


def heartbeat(v: Vehicle) -> None:
    """Emit HEARTBEAT."""
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    if v.behaviour is not Behaviour.HOLD or v.autopilot is Autopilot.PX4:
        base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
    if v.behaviour is Behaviour.MISSION:
        base |= M.MAV_MODE_FLAG_AUTO_ENABLED
    if v.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    ap = (
        M.MAV_AUTOPILOT_ARDUPILOTMEGA if v.autopilot is Autopilot.ARDUPILOT else M.MAV_AUTOPILOT_PX4
    )
    status = system_status(v)
    v._emit(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, ap, base, v.custom_mode, status, 3))


def sensors_health(v: Vehicle) -> int:
    """SYS_STATUS ``onboard_control_sensors_health``."""
    health = int(SENSORS)
    t = v.since_boot_s
    if v.hard_failed:
        health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
    if not v.readiness.ready(t):
        health &= ~(M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_PREARM_CHECK)
    if not v.readiness.attitude_ok(t):
        health &= ~M.MAV_SYS_STATUS_AHRS
    if v.hard_failed or v.battery.empty:
        health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
    return health


def sys_status(v: Vehicle) -> None:
    """Emit SYS_STATUS."""
    b = v.battery
    v._emit(
        M.MAVLink_sys_status_message(
            SENSORS,
            SENSORS,
            sensors_health(v),
            250,
            clamp_int(b.voltage_v * 1000.0, 0, 65534),
            clamp_int(b.current_a * 100.0, -32768, 32767),
            clamp_int(b.remaining_pct, 0, 100),
            0,
            v.stats.bad_frames & 0xFFFF,
            0,
            0,
            0,
            0,
        )
    )


def gps_raw_int(v: Vehicle) -> None:
    """Emit GPS_RAW_INT (no fix and no position before the pre-arm period ends)."""
    fix, sats = v.readiness.gps(v.since_boot_s)
    pm = v.pm
    if fix < M.GPS_FIX_TYPE_3D_FIX:
        v._emit(
            M.MAVLink_gps_raw_int_message(
                v._unix_us(), fix, 0, 0, 0, UNKNOWN_U16, UNKNOWN_U16, 0, 0, sats
            )
        )
        return
    lat, lon = v._latlon()
    v._emit(
        M.MAVLink_gps_raw_int_message(
            v._unix_us(),
            fix,
            lat_e7(lat),
            lon_e7(lon),
            mm_i32(GROUND_AMSL_M + pm.up_m),
            80,
            120,
            clamp_int(pm.ground_speed_m_s * 100.0, 0, 65534),
            clamp_int(math.degrees(pm.course_rad()) % 360.0 * 100.0, 0, 35999),
            sats,
        )
    )


def ekf_status_report(v: Vehicle) -> None:
    """Emit EKF_STATUS_REPORT (ArduPilot's; variances small once converged)."""
    flags = v.readiness.ekf_flags(v.since_boot_s)
    var = 0.05 if v.readiness.ready(v.since_boot_s) else 1.0
    v._emit(M.MAVLink_ekf_status_report_message(flags, var, var, var, 0.05, 0.0, 0.0))
