"""Encoded autopilot messages for the readiness and reboot tests (decoded as the link would)."""

from __future__ import annotations

from typing import Any

from companion.mavlink.dialect import mavlink2 as M

_TX = M.MAVLink(None, srcSystem=2, srcComponent=1)
_RX = M.MAVLink(None, srcSystem=200, srcComponent=191)

SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_AHRS
)
EKF_GOOD = (
    M.EKF_ATTITUDE
    | M.EKF_VELOCITY_HORIZ
    | M.EKF_VELOCITY_VERT
    | M.EKF_POS_HORIZ_REL
    | M.EKF_POS_HORIZ_ABS
    | M.EKF_POS_VERT_ABS
)


def wire(msg: Any) -> Any:
    """``msg`` encoded and decoded again (what the endpoint hands on)."""
    return _RX.decode(bytearray(msg.pack(_TX)))


def heartbeat(
    status: int = M.MAV_STATE_STANDBY, autopilot: int = M.MAV_AUTOPILOT_ARDUPILOTMEGA
) -> Any:
    return wire(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, autopilot, 0, 0, status, 3))


def sys_status(health: int = SENSORS, present: int = SENSORS) -> Any:
    return wire(
        M.MAVLink_sys_status_message(present, present, health, 0, 16000, 100, 90, 0, 0, 0, 0, 0, 0)
    )


def gps(fix: int = M.GPS_FIX_TYPE_3D_FIX, sats: int = 10) -> Any:
    return wire(M.MAVLink_gps_raw_int_message(0, fix, 0, 0, 0, 100, 100, 0, 0, sats))


def ekf(flags: int = EKF_GOOD) -> Any:
    return wire(M.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.1, 0.0))


def landed(state: int = M.MAV_LANDED_STATE_ON_GROUND) -> Any:
    return wire(M.MAVLink_extended_sys_state_message(0, state))


def text(t: str, severity: int = M.MAV_SEVERITY_CRITICAL) -> Any:
    return wire(M.MAVLink_statustext_message(severity, t.encode()))


def attitude(time_boot_ms: int) -> Any:
    return wire(M.MAVLink_attitude_message(time_boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
