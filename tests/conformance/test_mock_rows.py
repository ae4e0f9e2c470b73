"""The conformance table on the mock's side: each row's behaviour, asserted on the sans-IO
:class:`sitl_mock.vehicle.Vehicle` driven with pymavlink-encoded frames (no sockets)."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest

from companion.core.skyway import offset_deg
from sitl_mock.common import GROUND_AMSL_M, Phase
from sitl_mock.modes import Autopilot
from tests.conformance.rows import covers
from tests.sitl_mock.helpers import HOME, Gcs, M, make_vehicle

POSITION_ONLY = 0b110111111000
"""SET_POSITION_TARGET type mask: position only (velocity, acceleration, yaw ignored)."""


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
    gcs.guided()  # a position mode: arming needs the GPS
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
    gcs.guided()
    msgs = gcs.run(65.0)
    said = [m for m in msgs if m.get_type() == "STATUSTEXT" and "3D Fix" in m.text]
    assert len(said) == 2  # at 30 s and 60 s
    assert {m.severity for m in said} == {M.MAV_SEVERITY_CRITICAL}


def test_ardupilot_early_arm_also_says_the_ekf_attitude_is_bad() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gcs.run(0.5)
    assert _arm(gcs) == (M.MAV_RESULT_FAILED, ["PreArm: EKF attitude is bad"])  # STABILIZE
    gcs.guided()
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


def _reposition(gcs: Gcs, north_m: float, rel_alt_m: float, flags: int = 1) -> int:
    lat, lon = offset_deg(HOME[0], HOME[1], north_m, 0.0)
    return gcs.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -1, flags, 0, math.nan,
        round(lat * 1e7), round(lon * 1e7), rel_alt_m,
    )  # fmt: skip


def _up(gcs: Gcs, alt_m: float = 15.0) -> None:
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    z = alt_m if gcs.v.autopilot is Autopilot.ARDUPILOT else GROUND_AMSL_M + alt_m
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, z) == M.MAV_RESULT_ACCEPTED
    gcs.run(alt_m / 2.0 + 8.0)
    assert gcs.v.phase is Phase.AIRBORNE


@covers("AP_TAKEOFF_GUIDED_ONLY", "mock")
def test_ardupilot_takeoff_fails_outside_guided_and_flies_in_guided() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert v.state().mode == "STABILIZE"
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15) == M.MAV_RESULT_FAILED
    gcs.run(2.0)
    assert v.phase is Phase.LANDED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED  # GUIDED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15) == M.MAV_RESULT_ACCEPTED
    gcs.run(15.0)
    assert v.state().phase is Phase.AIRBORNE and v.pm.up_m == pytest.approx(15.0, abs=0.3)
    assert v.state().mode == "GUIDED"


@covers("AP_ZERO_UNUSED_PARAMS", "mock")
def test_ardupilot_command_long_nan_is_denied_and_counted_zero_is_flown() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    before = v.stats.malformed
    nan = math.nan
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, 15) == M.MAV_RESULT_DENIED
    assert v.stats.malformed == before + 1 and v.phase is Phase.LANDED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15) == M.MAV_RESULT_ACCEPTED
    gcs.run(12.0)
    # NAV_LAND with NaN lat/lon as COMMAND_LONG: denied too; zeros land where it is
    assert gcs.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, 0) == M.MAV_RESULT_DENIED
    assert v.stats.malformed == before + 2
    # COMMAND_INT: NaN in DO_REPOSITION's yaw is defined; NaN in z is not
    assert _reposition(gcs, 50.0, 20.0) == M.MAV_RESULT_ACCEPTED
    assert _reposition(gcs, 50.0, nan) == M.MAV_RESULT_DENIED
    assert v.stats.malformed == before + 3


def test_px4_accepts_nan_where_px4_defines_it() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    nan = math.nan
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    takeoff = gcs.command(M.MAV_CMD_NAV_TAKEOFF, nan, 0, 0, nan, nan, nan, GROUND_AMSL_M + 12)
    assert takeoff == M.MAV_RESULT_ACCEPTED
    gcs.run(15.0)
    assert _reposition(gcs, 40.0, 20.0) == M.MAV_RESULT_ACCEPTED  # yaw NaN
    assert gcs.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan) == M.MAV_RESULT_ACCEPTED
    assert v.stats.malformed == 0


@covers("AP_REPOSITION_FALLBACK", "mock")
def test_old_ardupilot_answers_reposition_unsupported_and_flies_targets_in_guided() -> None:
    v, _ = make_vehicle(reposition_supported=False)
    gcs = Gcs(v)
    _up(gcs)
    assert _reposition(gcs, 80.0, 20.0) == M.MAV_RESULT_UNSUPPORTED
    lat, lon = offset_deg(HOME[0], HOME[1], 80.0, 0.0)
    target = M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY,
        round(lat * 1e7), round(lon * 1e7), 20.0, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 5) == M.MAV_RESULT_ACCEPTED  # LOITER
    gcs.send(target)
    gcs.run(5.0)
    assert v.pm.target_north_m == pytest.approx(0.0, abs=0.5)  # ignored outside GUIDED
    gcs.guided()
    gcs.send(target)
    gcs.run(40.0)
    assert v.pm.north_m == pytest.approx(80.0, abs=1.0) and v.pm.up_m == pytest.approx(20.0, 0.1)


def test_ardupilot_reposition_outside_guided_needs_the_change_mode_flag() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    _up(gcs)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 5) == M.MAV_RESULT_ACCEPTED  # LOITER
    assert _reposition(gcs, 30.0, 20.0, flags=0) == M.MAV_RESULT_DENIED
    assert _reposition(gcs, 30.0, 20.0, flags=1) == M.MAV_RESULT_ACCEPTED
    assert v.state().mode == "GUIDED"


@covers("AP_CHANGE_SPEED", "mock")
def test_change_speed_sets_the_guided_ground_speed() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    _up(gcs)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 6.0, -1) == M.MAV_RESULT_ACCEPTED
    assert _reposition(gcs, 300.0, 15.0) == M.MAV_RESULT_ACCEPTED
    gcs.run(20.0)
    assert v.pm.ground_speed_m_s == pytest.approx(6.0, abs=0.1)


@covers("AP_LAND", "mock")
def test_ardupilot_nav_land_or_land_mode_lands_where_it_is() -> None:
    for how in ("command", "mode"):
        v, _ = make_vehicle()
        gcs = Gcs(v)
        _up(gcs)
        assert _reposition(gcs, 40.0, 15.0) == M.MAV_RESULT_ACCEPTED
        gcs.run(20.0)
        if how == "command":
            assert gcs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        else:
            assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 9) == M.MAV_RESULT_ACCEPTED
        assert v.state().mode == "LAND"
        gcs.run(30.0)
        assert v.phase is Phase.LANDED and v.pm.north_m == pytest.approx(40.0, abs=1.0)


@covers("PX4_TAKEOFF", "mock")
def test_px4_takeoff_flies_auto_takeoff_then_holds() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    takeoff = gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, GROUND_AMSL_M + 12)
    assert takeoff == M.MAV_RESULT_ACCEPTED
    assert v.state().mode == "AUTO.TAKEOFF"
    gcs.run(15.0)
    assert v.state().mode == "AUTO.LOITER" and v.pm.up_m == pytest.approx(12.0, abs=0.3)


@covers("PX4_REPOSITION_HOLD", "mock")
def test_px4_reposition_flies_in_hold() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    _up(gcs)
    assert _reposition(gcs, 60.0, 15.0) == M.MAV_RESULT_ACCEPTED
    assert v.state().mode == "AUTO.LOITER"
    gcs.run(30.0)
    assert v.pm.north_m == pytest.approx(60.0, abs=1.0)


@covers("PX4_LAND", "mock")
def test_px4_nav_land_flies_auto_land() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    _up(gcs)
    assert gcs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert v.state().mode == "AUTO.LAND"
    gcs.run(30.0)
    assert v.phase is Phase.LANDED


@covers("PX4_MODE_ENCODING", "mock")
def test_px4_custom_mode_is_main_and_sub_mode_shifted() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    assert gcs.last("HEARTBEAT", gcs.run(1.5)).custom_mode == (4 << 16) | (3 << 24)  # Hold
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 6) == M.MAV_RESULT_ACCEPTED  # AUTO.LAND
    assert gcs.last("HEARTBEAT", gcs.run(1.5)).custom_mode == (4 << 16) | (6 << 24)


@covers("LANDED_STATE", "mock")
def test_extended_sys_state_says_on_ground_then_in_air() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    assert gcs.last("EXTENDED_SYS_STATE", gcs.run(1.5)).landed_state == (
        M.MAV_LANDED_STATE_ON_GROUND
    )
    _up(gcs)
    assert gcs.last("EXTENDED_SYS_STATE", gcs.run(1.5)).landed_state == M.MAV_LANDED_STATE_IN_AIR


@covers("FLOW_FROM_HEARTBEAT", "mock")
def test_heartbeat_autopilot_and_autopilot_version_capabilities() -> None:
    for autopilot, ap_id in ((Autopilot.ARDUPILOT, 3), (Autopilot.PX4, 12)):
        v, _ = make_vehicle(autopilot=autopilot)
        gcs = Gcs(v)
        assert gcs.last("HEARTBEAT", gcs.run(1.5)).autopilot == ap_id
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
        caps = gcs.last("AUTOPILOT_VERSION").capabilities
        assert caps & M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        assert caps & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def _upload(gcs: Gcs, items: list[tuple[int, float, float, float]]) -> None:
    """Upload (command, lat_deg, lon_deg, rel_alt_m) items, as a ground station does."""
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    for _ in items:
        req = gcs.last("MISSION_REQUEST_INT", gcs.run(0.1))
        cmd, lat, lon, z = items[req.seq]
        x, y = round(lat * 1e7), round(lon * 1e7)
        gcs.send(
            M.MAVLink_mission_item_int_message(1, 1, req.seq, rel, cmd, 0, 1, 0, 0, 0, 0, x, y, z)
        )
    assert gcs.last("MISSION_ACK", gcs.run(0.1)).type == M.MAV_MISSION_ACCEPTED


def _download(gcs: Gcs, seq: int) -> Any:
    gcs.send(M.MAVLink_mission_request_int_message(1, 1, seq, 0))
    return gcs.last("MISSION_ITEM_INT", gcs.run(0.1))


@covers("AP_MISSION_ITEM0_HOME", "mock")
def test_ardupilot_item_0_becomes_home_and_is_never_flown() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    a = offset_deg(HOME[0], HOME[1], 200.0, 0.0)
    b = offset_deg(HOME[0], HOME[1], 0.0, 150.0)
    wp = M.MAV_CMD_NAV_WAYPOINT
    _upload(gcs, [(wp, *a, 20.0), (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 15.0), (wp, *b, 20.0)])
    item0 = _download(gcs, 0)
    assert (item0.x, item0.y) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7))
    assert item0.frame == M.MAV_FRAME_GLOBAL
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    msgs = gcs.run(60.0)
    assert [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"] == [1, 2]
    north = [m.x for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert max(north) < 5.0  # never went to the first uploaded waypoint
    assert v.pm.east_m == pytest.approx(150.0, abs=2.5)  # within the acceptance radius


@covers("AP_AUTO_NEEDS_TAKEOFF", "mock")
def test_ardupilot_refuses_auto_on_the_ground_without_a_takeoff_item() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    b = offset_deg(HOME[0], HOME[1], 0.0, 150.0)
    _upload(gcs, [(M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0), (M.MAV_CMD_NAV_WAYPOINT, *b, 20.0)])
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    gcs.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, *[0] * 5))
    msgs = gcs.run(0.1)
    assert _texts(msgs) == ["Auto: Missing Takeoff Cmd"]
    assert gcs.last("COMMAND_ACK", msgs).result == M.MAV_RESULT_FAILED
    assert v.state().mode == "STABILIZE"
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_FAILED
    gcs.run(5.0)
    assert v.phase is Phase.LANDED


@covers("AP_AUTO_NEEDS_TAKEOFF", "mock")
def test_px4_mission_without_takeoff_item_takes_off_by_itself() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    b = offset_deg(HOME[0], HOME[1], 0.0, 150.0)
    _upload(gcs, [(M.MAV_CMD_NAV_WAYPOINT, *b, 20.0)])
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    gcs.run(60.0)
    assert v.pm.east_m == pytest.approx(150.0, abs=2.5) and v.pm.up_m == pytest.approx(20.0, 0.1)


def _params(gcs: Gcs) -> dict[str, Any]:
    gcs.send(M.MAVLink_param_request_list_message(gcs.v.sysid, 1))
    return {m.param_id: m for m in gcs.run(0.1) if m.get_type() == "PARAM_VALUE"}


@covers("TYPED_PARAMS", "mock")
def test_ardupilot_params_have_real_names_types_and_c_cast_values() -> None:
    v, _ = make_vehicle(sysid=7)
    gcs = Gcs(v)
    p = _params(gcs)
    want = {
        "SYSID_THISMAV": (M.MAV_PARAM_TYPE_INT16, 7.0),
        "ARMING_CHECK": (M.MAV_PARAM_TYPE_INT32, 1.0),  # no "Arming checks disabled"
        "FENCE_ENABLE": (M.MAV_PARAM_TYPE_INT8, 0.0),  # no fence to breach
        "FENCE_TYPE": (M.MAV_PARAM_TYPE_INT8, 7.0),
        "FENCE_ACTION": (M.MAV_PARAM_TYPE_INT8, 1.0),
        "FENCE_ALT_MAX": (M.MAV_PARAM_TYPE_REAL32, 100.0),
        "FENCE_RADIUS": (M.MAV_PARAM_TYPE_REAL32, 300.0),
        "BATT_MONITOR": (M.MAV_PARAM_TYPE_INT8, 4.0),
        "BATT_LOW_VOLT": (M.MAV_PARAM_TYPE_REAL32, 10.5),
        "RTL_ALT": (M.MAV_PARAM_TYPE_INT16, 1500.0),
        "DISARM_DELAY": (M.MAV_PARAM_TYPE_INT8, 10.0),
        "WPNAV_ACCEL": (M.MAV_PARAM_TYPE_REAL32, 400.0),  # the airframe's 4 m/s/s (issue 17)
    }
    for name, (ptype, value) in want.items():
        assert (p[name].param_type, p[name].param_value) == (ptype, value), name
    for name in ("BATT_CAPACITY", "WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN"):
        assert name in p
    assert {m.param_count for m in p.values()} == {len(p)}
    assert sorted(m.param_index for m in p.values()) == list(range(len(p)))


@covers("TYPED_PARAMS", "mock")
def test_px4_params_have_real_names_types_and_bytewise_integers() -> None:
    v, _ = make_vehicle(sysid=3, autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    p = _params(gcs)

    def as_int(m: Any) -> int:
        return int(struct.unpack("<i", struct.pack("<f", m.param_value))[0])

    assert p["MAV_SYS_ID"].param_type == M.MAV_PARAM_TYPE_INT32 and as_int(p["MAV_SYS_ID"]) == 3
    for name, value in (("NAV_DLL_ACT", 0), ("NAV_RCL_ACT", 2), ("COM_ARM_WO_GPS", 1),
                        ("COM_RC_IN_MODE", 3)):  # fmt: skip
        assert p[name].param_type == M.MAV_PARAM_TYPE_INT32 and as_int(p[name]) == value, name
    for name in ("MPC_XY_CRUISE", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN",
                 "NAV_ACC_RAD", "MIS_TAKEOFF_ALT"):  # fmt: skip
        assert p[name].param_type == M.MAV_PARAM_TYPE_REAL32, name
    assert p["NAV_ACC_RAD"].param_value == pytest.approx(10.0)
    # setting an INT32 bytewise
    wire = struct.unpack("<f", struct.pack("<i", 1))[0]
    gcs.send(M.MAVLink_param_set_message(3, 1, b"NAV_DLL_ACT", wire, M.MAV_PARAM_TYPE_INT32))
    assert as_int(gcs.last("PARAM_VALUE", gcs.run(0.1))) == 1
    assert v.params.get("NAV_DLL_ACT") == 1.0


def test_param_set_rejects_read_only_out_of_range_and_non_integral() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    for name, value in ((b"SYSID_THISMAV", 9.0), (b"FENCE_ENABLE", 3.0), (b"RTL_ALT", 1500.5)):
        gcs.send(M.MAVLink_param_set_message(1, 1, name, value, M.MAV_PARAM_TYPE_INT32))
        reply = gcs.last("PARAM_VALUE", gcs.run(0.1))
        assert reply.param_value == v.params.get(name.decode()) != value


def test_autopilot_version_says_how_params_are_encoded() -> None:
    for autopilot, bit in (
        (Autopilot.ARDUPILOT, M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST),
        (Autopilot.PX4, M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE),
    ):
        v, _ = make_vehicle(autopilot=autopilot)
        gcs = Gcs(v)
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
        caps = gcs.last("AUTOPILOT_VERSION").capabilities
        assert caps & bit
        other = M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST ^ (
            M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        )
        assert not caps & (other & ~bit)


def test_arming_check_0_skips_the_prearm_checks_on_ardupilot() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gcs.send(M.MAVLink_param_set_message(1, 1, b"ARMING_CHECK", 0.0, M.MAV_PARAM_TYPE_INT32))
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


@covers("REBOOT", "mock")
def test_reboot_restarts_the_autopilot_from_time_boot_0() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gcs.run(20.0)
    assert gcs.last("ATTITUDE").time_boot_ms > 19_000
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 200_000) == 0
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    # refused while armed, as ArduPilot does (no force)
    assert gcs.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_FAILED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 7) == M.MAV_RESULT_UNSUPPORTED
    gcs.send(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, *[0] * 6)
    )
    msgs = gcs.run(3.0)
    ack = next(m for m in msgs if m.get_type() == "COMMAND_ACK")
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert "Initialising APM" in _texts(msgs)
    boot_ms = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    assert boot_ms[0] < 200 and boot_ms[-1] < 3_100  # from 0 again
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert 2 <= len(hb) <= 4  # the 5 Hz request is forgotten: 1 Hz default again
    assert hb[-1].custom_mode == 0 and not hb[-1].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert gcs.last("GPS_RAW_INT", msgs).fix_type == M.GPS_FIX_TYPE_NO_FIX  # pre-arm again
    assert v.reboots == 1


@covers("REBOOT", "mock")
def test_a_reboot_in_the_air_is_a_hard_failure() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    _up(gcs)
    v.reboot(gcs.t)
    assert not v.armed and v.phase is Phase.FALLING
    gcs.run(40.0)
    assert v.state().phase is Phase.STOPPED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED


def test_ardupilot_disarms_by_itself_when_armed_without_a_takeoff() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    gcs.run(9.0)
    assert v.armed
    gcs.run(2.0)
    assert not v.armed  # DISARM_DELAY = 10 s


def test_ardupilot_arms_in_stabilize_once_the_attitude_is_good_but_guided_needs_the_fix() -> None:
    v, _ = make_vehicle(prearm_s=10.0)
    gcs = Gcs(v)
    gcs.run(3.0)
    assert _arm(gcs) == (M.MAV_RESULT_ACCEPTED, [])  # STABILIZE needs no position
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_FAILED  # armed: no GUIDED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    gcs.guided()  # disarmed mode changes need no position
    result, texts = _arm(gcs)
    assert result == M.MAV_RESULT_FAILED and texts == ["PreArm: Need 3D Fix"]


def test_ardupilot_nav_land_ignores_its_lat_lon() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    _up(gcs)
    lat, lon = offset_deg(HOME[0], HOME[1], 40.0, 0.0)
    assert gcs.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, lat, lon, 0) == M.MAV_RESULT_ACCEPTED
    gcs.run(30.0)
    assert v.phase is Phase.LANDED and abs(v.pm.north_m) < 0.5


@covers("ACK_TO_SENDER", "mock")
def test_command_ack_goes_only_to_the_link_the_command_came_from() -> None:
    v, _ = make_vehicle()
    v.addressed_to_send(1.0)
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, *[0] * 6)
    v.receive(bytes(cmd.pack(mav)), 1.0, src="link-b")
    out = v.addressed_to_send(1.0) + v.addressed_to_send(2.0)
    rx = M.MAVLink(None, srcSystem=254, srcComponent=1)
    sent = [(m.get_type(), o.to) for o in out for m in rx.parse_buffer(o.data) or []]
    assert [to for name, to in sent if name == "COMMAND_ACK"] == ["link-b"]
    assert {to for name, to in sent if name == "HEARTBEAT"} == {None}
    assert all(o.is_for("link-b") for o in out)
    assert not [o for o in out if o.is_for("link-a") and o.to == "link-b"]
