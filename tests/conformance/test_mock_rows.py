"""The conformance table on the mock's side: each row's behaviour, asserted on the sans-IO
:class:`sitl_mock.vehicle.Vehicle` driven with pymavlink-encoded frames (no sockets)."""

from __future__ import annotations

from typing import Any

from sitl_mock.modes import Autopilot
from tests.conformance.rows import covers
from tests.sitl_mock.helpers import Gcs, M, make_vehicle


def _texts(msgs: list[Any]) -> list[str]:
    """STATUSTEXT texts, chunks (MAVLink 2 ``id`` / ``chunk_seq``) joined."""
    out: list[str] = []
    last_id = 0
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id and m.id == last_id and m.chunk_seq > 0:
            out[-1] += m.text
        else:
            out.append(m.text)
        last_id = m.id
    return out


def _arm(gcs: Gcs) -> tuple[int, list[str]]:
    """ARM; the result and the STATUSTEXTs that came with it."""
    gcs.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, *[0] * 6))
    msgs = gcs.run(0.1)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1
    return int(acks[0].result), _texts(msgs)


@covers("PREARM_NEED_3D_FIX", "mock")
def test_ardupilot_refuses_arm_with_need_3d_fix_until_the_prearm_period_ends() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    msgs = gcs.run(5.0)
    gps = gcs.last("GPS_RAW_INT", msgs)
    assert (gps.fix_type, gps.satellites_visible) == (M.GPS_FIX_TYPE_NO_FIX, 0)
    result, texts = _arm(gcs)
    assert result == M.MAV_RESULT_FAILED and "PreArm: Need 3D Fix" in texts
    assert not v.armed
    msgs = gcs.run(6.0)
    gps = gcs.last("GPS_RAW_INT", msgs)
    assert gps.fix_type >= M.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 6
    assert _arm(gcs) == (M.MAV_RESULT_ACCEPTED, [])


def test_ardupilot_prearm_text_is_critical_and_repeated_every_30_s_while_disarmed() -> None:
    v, _ = make_vehicle(prearm_s=100.0)
    gcs = Gcs(v)
    msgs = gcs.run(65.0)
    said = [m for m in msgs if m.get_type() == "STATUSTEXT" and "3D Fix" in m.text]
    assert len(said) == 2  # at 30 s and 60 s
    assert {m.severity for m in said} == {M.MAV_SEVERITY_CRITICAL}


def test_ardupilot_early_arm_also_says_the_ekf_attitude_is_bad() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gcs.run(0.5)
    result, texts = _arm(gcs)
    assert result == M.MAV_RESULT_FAILED
    assert texts == ["PreArm: EKF attitude is bad", "PreArm: Need 3D Fix"]


@covers("PREARM_NEED_3D_FIX", "mock")
def test_px4_rejects_arm_temporarily_with_its_own_words() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4, prearm_s=10.0)
    gcs = Gcs(v)
    gcs.run(3.0)
    result, texts = _arm(gcs)
    assert result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert texts == ["Arming denied: Resolve system health failures first"]
    gcs.run(8.0)
    assert _arm(gcs)[0] == M.MAV_RESULT_ACCEPTED


def test_force_arm_skips_the_checks_on_ardupilot() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989) == M.MAV_RESULT_ACCEPTED


def test_not_strict_is_ready_at_once() -> None:
    v, _ = make_vehicle(prearm_s=10.0, strict=False)
    gcs = Gcs(v)
    gcs.run(0.5)
    assert _arm(gcs) == (M.MAV_RESULT_ACCEPTED, [])


@covers("AP_EKF_STATUS", "mock")
def test_ekf_status_report_flags_converge_over_the_prearm_period() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    boot = [m for m in gcs.run(1.0) if m.get_type() == "EKF_STATUS_REPORT"]
    assert len(boot) >= 1  # streamed at about 2 Hz by default
    assert boot[-1].flags & (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_POS_HORIZ_ABS) == 0
    mid = gcs.last("EKF_STATUS_REPORT", gcs.run(4.0))
    assert mid.flags & M.EKF_ATTITUDE and not mid.flags & M.EKF_POS_HORIZ_ABS
    assert mid.flags & M.EKF_CONST_POS_MODE
    good = gcs.last("EKF_STATUS_REPORT", gcs.run(6.0))
    assert good.flags == 831  # a converged EKF3 with a 3D fix
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT) == 0


def test_px4_sends_no_ekf_status_report() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    assert all(m.get_type() != "EKF_STATUS_REPORT" for m in gcs.run(3.0))
    req = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT)
    assert req == M.MAV_RESULT_DENIED


@covers("SYS_STATUS_HEALTH", "mock")
def test_sys_status_gps_ahrs_and_prearm_bits_are_unhealthy_until_ready() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gps, ahrs, pre = (
        M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_AHRS, M.MAV_SYS_STATUS_PREARM_CHECK,
    )  # fmt: skip
    boot = gcs.last("SYS_STATUS", gcs.run(1.0))
    for bit in (gps, ahrs, pre):
        assert boot.onboard_control_sensors_present & bit
        assert boot.onboard_control_sensors_enabled & bit
        assert not boot.onboard_control_sensors_health & bit
    mid = gcs.last("SYS_STATUS", gcs.run(4.0))
    assert mid.onboard_control_sensors_health & ahrs
    assert not mid.onboard_control_sensors_health & (gps | pre)
    ready = gcs.last("SYS_STATUS", gcs.run(6.0))
    assert ready.onboard_control_sensors_health & (gps | ahrs | pre) == gps | ahrs | pre


def test_heartbeat_system_status_during_boot() -> None:
    ap, _ = make_vehicle(prearm_s=10.0)
    assert Gcs(ap).last("HEARTBEAT", Gcs(ap).run(0.5)).system_status == M.MAV_STATE_STANDBY
    px4, _ = make_vehicle(autopilot=Autopilot.PX4, prearm_s=10.0)
    g = Gcs(px4)
    assert g.last("HEARTBEAT", g.run(0.5)).system_status == M.MAV_STATE_BOOT
    assert g.last("HEARTBEAT", g.run(2.0)).system_status == M.MAV_STATE_STANDBY
