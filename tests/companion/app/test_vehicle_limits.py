"""Reading (and raising) a vehicle's envelope against the mock autopilots, sans-IO."""

from __future__ import annotations

import pytest

from companion.app.vehicle_limits import VehicleLimits
from companion.mavlink.dialect import mavlink2 as M
from sitl_mock.dynamics import Limits
from sitl_mock.modes import Autopilot
from sitl_mock.vehicle import Vehicle
from tests.sitl_mock.helpers import Gcs, make_vehicle

AP_ID = {Autopilot.ARDUPILOT: M.MAV_AUTOPILOT_ARDUPILOTMEGA, Autopilot.PX4: M.MAV_AUTOPILOT_PX4}


def settle(vl: VehicleLimits, v: Vehicle, *, answer: bool = True, until_s: float = 30.0) -> None:
    """Exchange with the mock in 0.1 s steps until the envelope is settled (bounded)."""
    gcs = Gcs(v)
    t = 0.0
    while not vl.settled and t < until_s:
        for m in vl.poll(t, AP_ID[v.autopilot], v.sysid):
            if answer:
                gcs.send(m)
        for m in gcs.run(0.1):
            vl.on_message(m, m.get_srcSystem(), m.get_srcComponent(), gcs.t)
        t = gcs.t


def test_ardupilot_sitl_like_vehicle_gives_its_envelope() -> None:
    v, _ = make_vehicle(cruise_m_s=5.0, limits=Limits(max_speed_m_s=15.0, max_accel_m_s2=1.0))
    vl = VehicleLimits("vehicle", "read", planned_max_m_s=33.3)
    settle(vl, v)
    env = vl.envelope
    assert env is not None
    assert (env.max_speed_m_s, env.climb_m_s, env.accel_m_s2) == (5.0, 3.0, 1.0)
    assert env.battery_mah == pytest.approx(4480.0) and env.battery_v == pytest.approx(15.2)
    assert "WPNAV_SPEED=500" in env.source and "ANGLE_MAX=4500" in env.source
    (line,) = vl.take_log()  # one line per read set
    assert line.startswith("vehicle envelope: max 5.0 m/s")


def test_px4_envelope_uses_mpc_xy_vel_max_and_bytewise_cells() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4, limits=Limits(max_speed_m_s=12.0))
    vl = VehicleLimits("vehicle", "read", planned_max_m_s=33.3)
    settle(vl, v)
    env = vl.envelope
    assert env is not None and env.max_speed_m_s == 12.0
    assert env.battery_v == pytest.approx(15.2)  # BAT1_N_CELLS 4 (an INT32, bytewise)
    assert "BAT1_N_CELLS=4" in env.source


SET_CASES = [(Autopilot.ARDUPILOT, "WPNAV_SPEED", 2000.0), (Autopilot.PX4, "MPC_XY_VEL_MAX", 20.0)]


@pytest.mark.parametrize(("autopilot", "name", "want"), SET_CASES)
def test_set_raises_the_speed_limit_within_its_documented_maximum(
    autopilot: Autopilot, name: str, want: float
) -> None:
    v, _ = make_vehicle(autopilot=autopilot, cruise_m_s=5.0)
    v.params.set(name, 5.0 * (100.0 if autopilot is Autopilot.ARDUPILOT else 1.0))
    vl = VehicleLimits("vehicle", "set", planned_max_m_s=33.3)
    settle(vl, v)
    assert v.params.get(name) == want  # raised on the vehicle, to the documented 20 m/s
    assert vl.envelope is not None and vl.envelope.max_speed_m_s == 20.0
    (line,) = vl.take_log()
    assert f"raised {name} to {want:g} (reads back {want:g})" in line


def test_a_silent_vehicle_settles_with_nothing_and_says_what_is_missing() -> None:
    v, _ = make_vehicle()
    vl = VehicleLimits("vehicle", "read", planned_max_m_s=33.3)
    settle(vl, v, answer=False)
    assert vl.settled and vl.envelope is not None
    assert vl.envelope.max_speed_m_s is None
    (line,) = vl.take_log()
    assert "missing: WPNAV_SPEED" in line


def test_config_mode_reads_nothing_and_unknown_autopilots_are_not_waited_for() -> None:
    vl = VehicleLimits("config", "read", planned_max_m_s=33.3)
    assert vl.settled and vl.poll(0.0, 3, 1) == []
    other = VehicleLimits("vehicle", "read", planned_max_m_s=33.3)
    assert other.poll(0.0, None, 1) == [] and not other.settled  # no HEARTBEAT yet
    assert other.poll(0.1, 8, 1) == [] and other.settled  # MAV_AUTOPILOT_INVALID
    with pytest.raises(ValueError, match="vehicle_limits"):
        VehicleLimits("vehicle", "raise", planned_max_m_s=1.0)
