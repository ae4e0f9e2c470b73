"""The leg phase profile: kinematics equal the mock's point mass, energy equals its drain."""

from __future__ import annotations

import math

import pytest

from companion.core.compose.base import (
    SpeedPhase,
    leg_travel_s,
    phases_consumption_pct,
)
from companion.core.energy import G_M_S2, PAPER_PROFILE, power_w
from companion.core.flight_phases import (
    DEFAULT_PHASES,
    HOVER_AIRSPEED_M_S,
    FlightPhaseError,
    FlightPhases,
    accel_distance_m,
    accel_excess_s,
    after_cruise,
    before_cruise,
    brake_distance_m,
    brake_excess_s,
    climb_s,
    descent_s,
    leg_overhead_pct,
    overhead_s,
    speed_change_energy_j,
    takeoff_energy_j,
    vertical_move_s,
)
from sitl_mock.dynamics import Limits, PointMass

P = PAPER_PROFILE
DT = 0.05  # the mock's physics step


def _mock_power(pm: PointMass, payload_kg: float) -> float:
    """The mock vehicle's battery draw (sitl_mock.vehicle.Vehicle._flight_power_w)."""
    p = power_w(P, max(pm.airspeed_m_s, HOVER_AIRSPEED_M_S), payload_kg)
    if pm.vu_m_s > 0.0:
        mass = P.body_mass_kg + P.battery_mass_kg + payload_kg
        p += mass * G_M_S2 * pm.vu_m_s / P.power_efficiency
    return p


def test_the_mock_takes_its_limits_from_the_profile() -> None:
    lim = Limits()
    fp = DEFAULT_PHASES
    assert lim.max_accel_m_s2 == fp.accel_m_s2
    assert lim.climb_rate_m_s == fp.climb_rate_m_s
    assert lim.descent_rate_m_s == fp.descent_rate_m_s
    assert lim.land_rate_m_s == fp.land_rate_m_s
    assert lim.land_slow_alt_m == fp.land_slow_alt_m
    assert lim.max_vert_accel_m_s2 == fp.vert_accel_m_s2


def test_climb_time_and_energy_match_the_mock() -> None:
    payload = 0.6
    pm = PointMass(Limits())
    pm.set_target(0.0, 0.0, DEFAULT_PHASES.cruise_alt_m)
    t = energy = 0.0
    while abs(pm.up_m - DEFAULT_PHASES.cruise_alt_m) > 1e-3 or abs(pm.vu_m_s) > 1e-3:
        pm.step(DT)
        energy += _mock_power(pm, payload) * DT
        t += DT
        assert t < 60.0
    assert t == pytest.approx(climb_s(), abs=0.3)
    assert energy == pytest.approx(takeoff_energy_j(P, payload), rel=0.02)


def test_descent_time_matches_the_mock_landing() -> None:
    pm = PointMass(Limits())
    pm.up_m = DEFAULT_PHASES.cruise_alt_m
    pm.set_target(0.0, 0.0, -1.0)
    pm.hold_vertical = True  # the mock's land mode
    t = 0.0
    while pm.up_m > 0.0:
        pm.step(DT)
        t += DT
        assert t < 60.0
    assert t == pytest.approx(descent_s(), abs=0.15)


def test_horizontal_leg_time_and_energy_match_the_mock() -> None:
    """Accelerate, cruise, brake onto the target: time and energy as the planner adds them."""
    payload, v, dist = 0.5, P.base_speed_m_s, 2000.0
    pm = PointMass(Limits(max_speed_m_s=P.max_speed_m_s))
    pm.up_m = pm.target_up_m = DEFAULT_PHASES.cruise_alt_m
    pm.set_speed(v)
    pm.set_target(dist, 0.0, pm.up_m)
    t = energy = 0.0
    while pm.horizontal_distance_m > 0.2 or pm.ground_speed_m_s > 0.05:
        pm.step(DT)
        energy += _mock_power(pm, payload) * DT
        t += DT
        assert t < 300.0
    planned_t = dist / v + accel_excess_s(v) + brake_excess_s(v)
    assert t == pytest.approx(planned_t, abs=0.5)
    excess = (
        speed_change_energy_j(P, payload, v, DEFAULT_PHASES.accel_m_s2)
        + speed_change_energy_j(P, payload, v, DEFAULT_PHASES.brake_m_s2)
        - power_w(P, v, payload) * (accel_excess_s(v) + brake_excess_s(v))
    )
    planned_j = power_w(P, v, payload) * dist / v + excess
    assert energy == pytest.approx(planned_j, rel=0.01)


def test_vertical_move_profiles() -> None:
    assert vertical_move_s(0.0, 3.0, 3.0, 2.4) == 0.0
    long = vertical_move_s(100.0, 3.0, 3.0, 2.4)
    assert long == pytest.approx(100.0 / 3.0 + 0.5 + 0.625)
    assert vertical_move_s(0.5, 3.0, 3.0, 2.4) < vertical_move_s(1.0, 3.0, 3.0, 2.4)


def test_distances_and_excess_times() -> None:
    v = 29.0
    assert accel_distance_m(v) == pytest.approx(v * v / 8.0)
    assert brake_distance_m(v) == pytest.approx(v * v / 6.4)
    assert accel_excess_s(v) == pytest.approx(accel_distance_m(v) / v)
    assert brake_excess_s(v) == pytest.approx(brake_distance_m(v) / v)


def test_blocks_add_up_to_the_overhead() -> None:
    v1, v2 = 29.0, 22.0
    total = before_cruise(P, 0.5, v1).duration_s + after_cruise(P, 0.5, v2).duration_s
    assert total == pytest.approx(overhead_s(v1, v2))
    pct = before_cruise(P, 0.5, v1).pct(P) + after_cruise(P, 0.5, v2).pct(P)
    assert pct == pytest.approx(leg_overhead_pct(P, 0.5, v1, v2))
    assert leg_overhead_pct(P, 2.5, v1, v2) > leg_overhead_pct(P, 0.1, v1, v2) > 0.0


def test_leg_arithmetic_pays_the_phases_once_per_leg() -> None:
    phases = (SpeedPhase(60.0, 29.0), SpeedPhase(40.0, 25.0))
    assert leg_travel_s(phases) == pytest.approx(100.0 + overhead_s(29.0, 25.0))
    assert leg_travel_s(phases, None) == pytest.approx(100.0)
    cruise = phases_consumption_pct(P, 0.5, phases, 0.0, None)
    whole = phases_consumption_pct(P, 0.5, phases, 0.0, None, DEFAULT_PHASES)
    assert whole == pytest.approx(cruise + leg_overhead_pct(P, 0.5, 29.0, 25.0))


def test_custom_profile_changes_the_overhead() -> None:
    high = FlightPhases(cruise_alt_m=60.0)
    assert climb_s(high) > climb_s() and descent_s(high) > descent_s()
    assert takeoff_energy_j(P, 0.5, high) > takeoff_energy_j(P, 0.5)
    none = FlightPhases(arm_s=0.0, settle_s=0.0)
    assert overhead_s(20.0, 20.0, none) == pytest.approx(overhead_s(20.0, 20.0) - 3.0)


@pytest.mark.parametrize(
    "bad",
    [
        {"climb_rate_m_s": 0.0},
        {"accel_m_s2": -1.0},
        {"arm_s": -0.5},
        {"brake_fraction": 1.5},
        {"cruise_alt_m": math.nan},
    ],
)
def test_bad_profiles_are_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(FlightPhaseError):
        FlightPhases(**bad)
