"""The precursor of a scenario soft failure: visible in HIGHRES_IMU before the onset, energy
untouched until the onset, configurable and validated in scenario files."""

from __future__ import annotations

import math
from typing import Any

import pytest

from sitl_mock.scenario import DroneSpec, ScenarioError, SoftFailureSpec, loads_scenario
from sitl_mock.signature import vibration_offset_m_s2, wear_level
from tests.sitl_mock.helpers import Gcs, M, make_vehicle


def _cruise(spec: DroneSpec, until_s: float) -> tuple[Gcs, list[Any]]:
    v, world = make_vehicle(spec=spec)
    gcs = Gcs(v)
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20.0) == 0
    gcs.run(15.0)
    far = world.network.node(1)
    # a target far beyond node 1 so the drone cruises steadily for the whole test
    lat = v.home_lat_deg + 40.0 * (far.lat_deg - v.home_lat_deg)
    lon = v.home_lon_deg + 40.0 * (far.lon_deg - v.home_lon_deg)
    gcs.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 12.0, 1, 0,
                    math.nan, round(lat * 1e7), round(lon * 1e7), 20.0)  # fmt: skip
    msgs = gcs.run(until_s - gcs.t)
    return gcs, msgs


def _mean_yacc(msgs: list[Any], t0: float, t1: float) -> float:
    vals = [m.yacc for m in msgs if m.get_type() == "HIGHRES_IMU"
            and t0 <= m.time_usec / 1e6 - 1.7e9 < t1]  # fmt: skip
    assert len(vals) > 20
    return float(sum(vals)) / len(vals)


def test_precursor_grows_in_highres_imu_before_the_onset_and_energy_is_unchanged() -> None:
    soft = SoftFailureSpec(at_s=150.0, multiplier=1.8, precursor_s=100.0)
    worn, msgs = _cruise(DroneSpec(sysid=1, soft_failure=soft), 148.0)
    healthy, _ = _cruise(DroneSpec(sysid=1), 148.0)
    assert not worn.v.state().soft_failure  # the failure itself has not begun
    early = _mean_yacc(msgs, 30.0, 48.0)  # before the precursor window (starts at 50 s)
    late = _mean_yacc(msgs, 130.0, 148.0)  # wear 0.8-0.98
    assert abs(early) < 0.05
    assert late < early - 0.5  # a rectified sideways vibration of ~0.7 m/s^2
    # the energy model is untouched before the onset: same battery as the healthy twin
    assert worn.v.battery.energy_j == pytest.approx(healthy.v.battery.energy_j, rel=1e-12)
    worn.run(10.0)
    assert worn.v.state().soft_failure


def test_wear_level_and_offsets() -> None:
    s = SoftFailureSpec(at_s=100.0, multiplier=1.5, precursor_s=50.0)
    assert [wear_level(s, t) for t in (0.0, 50.0, 75.0, 100.0, 500.0)] == [0, 0, 0.5, 1, 1]
    assert wear_level(SoftFailureSpec(at_s=100.0, multiplier=1.5, precursor_s=0.0), 99.0) == 0
    assert wear_level(None, 99.0) == 0.0
    assert vibration_offset_m_s2(s, 10.0) == (0.0, 0.0, 0.0)


def test_scenario_keys_for_the_precursor() -> None:
    text = "[[drone]]\nid = 2\n[drone.soft_failure]\nat_s = 60\nmultiplier = 1.5\n"
    s = loads_scenario(text + "precursor_s = 30\nprecursor_vibration_m_s2 = 1.2\n", "x.toml")
    sf = s.drone(2).soft_failure
    assert sf is not None and sf.precursor_s == 30.0 and sf.precursor_vibration_m_s2 == 1.2
    assert loads_scenario(text, "x.toml").drone(2).soft_failure.precursor_s == 240.0  # type: ignore[union-attr]
    with pytest.raises(ScenarioError, match="precursor_s"):
        loads_scenario(text + "precursor_s = -1\n", "x.toml")
