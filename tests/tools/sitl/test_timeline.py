"""The probe's timeline: one line per change of what the autopilot reports."""

from __future__ import annotations

from companion.mavlink.dialect import mavlink2 as M
from tools.sitl.timeline import PREARM_CHECK, Timeline, ekf_flag_names, result_name, sensor_names

MAV = M.MAVLink(None, srcSystem=1, srcComponent=1)
GUIDED_ON_GROUND = (0x361FC2F, 0x361FC2F, 0x3719C2F)  # what ArduCopter 4.0 SITL reports


def test_repeated_messages_add_nothing_and_changes_one_line() -> None:
    tl = Timeline()
    gps = MAV.gps_raw_int_encode(0, 6, 0, 0, 0, 121, 65535, 0, 65535, 10)
    assert tl.on(gps, 0.5) == ["GPS_RAW_INT fix_type 6 satellites 10"]
    assert tl.on(gps, 0.7) == []
    ekf = MAV.ekf_status_report_encode(0x33F, 0, 0, 0, 0, 0)
    (line,) = tl.on(ekf, 8.1)
    assert line.startswith("EKF_STATUS_REPORT flags 0x33f ATTITUDE|") and "POS_HORIZ_ABS" in line


def test_sys_status_names_the_enabled_but_unhealthy_controllers() -> None:
    tl = Timeline()
    present, enabled, health = GUIDED_ON_GROUND
    msg = MAV.sys_status_encode(present, enabled, health, 0, 12587, 0, 100, 0, 0, 0, 0, 0, 0)
    (line,) = tl.on(msg, 2.3)
    assert "SENSOR_Z_ALTITUDE_CONTROL,SENSOR_XY_POSITION_CONTROL" in line
    assert "PREARM_CHECK present=False healthy=False" in line


def test_acks_and_texts_are_always_lines_and_time_boot_is_tracked() -> None:
    tl = Timeline()
    assert tl.on(MAV.command_ack_encode(192, 3), 1.0) == ["COMMAND_ACK DO_REPOSITION UNSUPPORTED"]
    assert tl.on(MAV.command_ack_encode(192, 3), 1.1) == ["COMMAND_ACK DO_REPOSITION UNSUPPORTED"]
    tl.on(MAV.global_position_int_encode(61_500, 0, 0, 0, 0, 0, 0, 0, 0), 1.2)
    assert tl.boot_s == 61.5
    assert tl.on(MAV.extended_sys_state_encode(3, 1), 1.3) == ["EXTENDED_SYS_STATE ON_GROUND"]


def test_bit_names() -> None:
    assert sensor_names(PREARM_CHECK) == ["PREARM_CHECK"]
    assert ekf_flag_names(0) == []
    assert result_name(4) == "FAILED" and result_name(99) == "99"
