"""The mock reports the envelope parameters and flies by them, as the real stacks do."""

from __future__ import annotations

import math
import struct

import pytest

from sitl_mock.dynamics import Limits
from sitl_mock.modes import Autopilot
from tests.sitl_mock.helpers import Gcs, M, make_vehicle
from tests.sitl_mock.test_vehicle import airborne, node1, reposition

ACCEPTED = M.MAV_RESULT_ACCEPTED
REAL32, INT16 = M.MAV_PARAM_TYPE_REAL32, M.MAV_PARAM_TYPE_INT16


def param_set(gcs: Gcs, name: str, value: float, ptype: int) -> float:
    gcs.send(M.MAVLink_param_set_message(gcs.v.sysid, 1, name.encode(), value, ptype))
    pv = [m for m in gcs.run(0.2) if m.get_type() == "PARAM_VALUE"]
    return float(pv[-1].param_value)


def top_ground_speed(gcs: Gcs, seconds: float) -> float:
    msgs = gcs.run(seconds)
    return max(float(m.groundspeed) for m in msgs if m.get_type() == "VFR_HUD")


def test_ardupilot_reports_its_envelope_parameters_with_their_types() -> None:
    v, _ = make_vehicle(cruise_m_s=5.0)
    gcs = Gcs(v)
    got = {}
    for name in ("WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_ACCEL", "ANGLE_MAX", "BATT_CAPACITY"):
        gcs.send(M.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
        pv = [m for m in gcs.run(0.2) if m.get_type() == "PARAM_VALUE"][-1]
        got[name] = (pv.param_value, pv.param_type)
    assert got["WPNAV_SPEED"] == (500.0, REAL32)
    assert got["ANGLE_MAX"] == (4500.0, INT16)
    assert got["WPNAV_ACCEL"] == (400.0, REAL32)


def test_px4_reports_bat1_n_cells_bytewise() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    gcs.send(M.MAVLink_param_request_read_message(1, 1, b"BAT1_N_CELLS", -1))
    pv = [m for m in gcs.run(0.2) if m.get_type() == "PARAM_VALUE"][-1]
    assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 4


def test_ardupilot_accepts_a_faster_change_speed_but_flies_its_lean_limited_top() -> None:
    """ArduCopter: DO_CHANGE_SPEED is ACCEPTED above WPNAV_SPEED and flown up to what the lean
    (ANGLE_MAX) allows: an unreachable planned speed shows in the flown ground speed."""
    v, w = make_vehicle(cruise_m_s=5.0, limits=Limits(max_speed_m_s=15.0))
    gcs = Gcs(v)
    assert param_set(gcs, "ANGLE_MAX", 3000.0, INT16) == 3000.0
    airborne(gcs)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 29.2, -1) == ACCEPTED
    lat, lon = node1(w)
    assert reposition(gcs, lat, lon, 20.0) == ACCEPTED
    top = top_ground_speed(gcs, 25.0)
    assert top == pytest.approx(15.0 * math.tan(math.radians(30.0)), abs=0.1)  # 8.66 m/s
    assert v.pm.requested_m_s == pytest.approx(29.2)  # asked, accepted, not flown


def test_ardupilot_position_target_flies_at_wpnav_speed() -> None:
    v, w = make_vehicle(cruise_m_s=5.0, limits=Limits(max_speed_m_s=15.0))
    gcs = Gcs(v)
    airborne(gcs)
    lat, lon = node1(w)
    assert reposition(gcs, lat, lon, 20.0) == ACCEPTED
    assert top_ground_speed(gcs, 20.0) == pytest.approx(5.0, abs=0.05)


def test_px4_caps_any_commanded_speed_at_mpc_xy_vel_max() -> None:
    v, w = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    assert param_set(gcs, "MPC_XY_VEL_MAX", 8.0, REAL32) == 8.0
    airborne(gcs)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 20.0, -1) == ACCEPTED
    lat, lon = node1(w)
    assert reposition(gcs, lat, lon, 20.0) == ACCEPTED
    assert top_ground_speed(gcs, 20.0) == pytest.approx(8.0, abs=0.05)
    # raising the limit in flight lets the commanded speed through
    assert param_set(gcs, "MPC_XY_VEL_MAX", 12.0, REAL32) == 12.0
    assert top_ground_speed(gcs, 10.0) == pytest.approx(12.0, abs=0.3)


def test_climb_and_acceleration_follow_their_parameters() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    assert param_set(gcs, "WPNAV_SPEED_UP", 100.0, REAL32) == 100.0
    assert param_set(gcs, "WPNAV_ACCEL", 100.0, REAL32) == 100.0
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20.0) == ACCEPTED
    climbs = [m.climb for m in gcs.run(12.0) if m.get_type() == "VFR_HUD"]
    assert max(climbs) == pytest.approx(1.0, abs=0.05)
    assert v.pm.limits.max_accel_m_s2 == 1.0
