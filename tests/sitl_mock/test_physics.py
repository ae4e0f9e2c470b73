"""Point-mass dynamics, battery and the shared world's pads."""

from __future__ import annotations

import math

import pytest

from companion.core.energy import PAPER_PROFILE
from companion.core.skyway import SkywayNetwork, SkywayNode
from sitl_mock.battery import Battery, open_circuit_v
from sitl_mock.dynamics import Limits, PointMass, Wind
from sitl_mock.world import World, WorldError


def fly(pm: PointMass, seconds: float, dt: float = 0.05) -> list[tuple[float, float]]:
    speeds = []
    for _ in range(round(seconds / dt)):
        before = (pm.vn_m_s, pm.ve_m_s)
        pm.step(dt)
        accel = math.hypot(pm.vn_m_s - before[0], pm.ve_m_s - before[1]) / dt
        speeds.append((pm.ground_speed_m_s, accel))
    return speeds


def test_reaches_target_at_commanded_speed_within_accel_limit() -> None:
    pm = PointMass(Limits(max_speed_m_s=20.0, max_accel_m_s2=3.0))
    pm.up_m = 10.0
    pm.set_target(500.0, 0.0, 10.0)
    pm.set_speed(12.0)
    trace = fly(pm, 80.0)
    assert max(s for s, _ in trace) == pytest.approx(12.0)
    assert max(a for _, a in trace) <= 3.0 + 1e-6
    assert pm.north_m == pytest.approx(500.0, abs=0.5)
    assert pm.ground_speed_m_s < 0.1


def test_speed_is_clamped_to_airframe_limit() -> None:
    pm = PointMass(Limits(max_speed_m_s=15.0))
    pm.set_speed(40.0)
    assert pm.speed_m_s == 15.0


def test_climb_and_descent_rates() -> None:
    lim = Limits(climb_rate_m_s=2.0, descent_rate_m_s=1.5)
    pm = PointMass(lim)
    pm.set_target(0.0, 0.0, 30.0)
    fly(pm, 5.0)
    assert pm.vu_m_s == pytest.approx(2.0)
    fly(pm, 20.0)
    assert pm.up_m == pytest.approx(30.0, abs=0.05)
    pm.set_target(0.0, 0.0, 0.0)
    fly(pm, 6.0)
    assert pm.vu_m_s == pytest.approx(-1.5)


def test_wind_airspeed_command() -> None:
    pm = PointMass(Limits(), Wind(north_m_s=0.0, east_m_s=4.0))
    pm.up_m = 20.0
    pm.set_target(2000.0, 0.0, 20.0)
    pm.set_speed(10.0, airspeed=True)
    fly(pm, 30.0)
    assert pm.airspeed_m_s == pytest.approx(10.0, rel=1e-3)
    assert pm.ground_speed_m_s == pytest.approx(math.sqrt(100.0 - 16.0), rel=1e-3)


def test_battery_energy_voltage_and_current() -> None:
    b = Battery.full(PAPER_PROFILE)
    v_full = b.voltage_v
    b.drain(300.0, 100.0)
    assert b.energy_j == pytest.approx(PAPER_PROFILE.battery_capacity_j - 30_000.0)
    assert b.current_a == pytest.approx(300.0 / b.voltage_v)
    assert b.voltage_v < v_full
    assert b.consumed_mah > 0
    b.drain(1e9, 10.0)
    assert b.empty and b.energy_j == 0.0
    b.charge(450.0, 10.0)
    assert b.energy_j == pytest.approx(4500.0)
    assert b.current_a < 0


def test_open_circuit_voltage_monotone() -> None:
    vs = [open_circuit_v(15.2, s / 20) for s in range(21)]
    assert vs == sorted(vs)
    assert vs[-1] == pytest.approx(15.2 * 4.2 / 3.8)


def _net(pads: int) -> SkywayNetwork:
    return SkywayNetwork(
        nodes=(SkywayNode(0, 40.0, -74.0, pads), SkywayNode(1, 40.01, -74.0, pads)),
        segments=((0, 1, 1112.0),),
    )


def test_pads_first_come_first_served() -> None:
    w = World(_net(2))
    assert [w.arrive(0, v) for v in (1, 2, 3, 4)] == [True, True, False, False]
    assert w.pad_state(0).waiting == (3, 4)
    w.leave(4)  # a waiting vehicle leaves: nobody moves up
    assert w.pad_state(0).holders == (1, 2)
    w.leave(2)
    assert w.has_pad(3) and not w.has_pad(4)
    assert w.node_of(3) == 0
    with pytest.raises(WorldError):
        w.arrive(1, 3)


def test_nearest_node_within_radius() -> None:
    w = World(_net(1), land_radius_m=30.0)
    near = w.nearest_node(40.0001, -74.0)
    assert near is not None and near[0] == 0 and near[1] == pytest.approx(11.1, abs=0.2)
    assert w.nearest_node(40.005, -74.0) is None
