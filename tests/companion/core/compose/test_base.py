"""Shared flight arithmetic, forecasts to degradations and plan types."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.charging import node_time_s
from companion.core.compose.base import (
    Decision,
    Degradation,
    FlightModel,
    MissionState,
    SpeedPhase,
    degradations_from_forecasts,
    depletion_time_s,
    node_time,
    phases_consumption_pct,
    phases_for,
)
from companion.core.energy import PAPER_PROFILE as P
from companion.core.energy import flight_energy_j, power_w
from companion.core.forecast import FailureForecast
from tests.companion.core.compose.nets import line_network, request


@settings(max_examples=60, deadline=None)
@given(
    ttf=st.floats(0.0, 5000.0),
    k=st.floats(1.0, 3.0),
    now=st.floats(0.0, 4000.0),
)
def test_forecasts_reach_the_composer_without_conversion(ttf: float, k: float, now: float) -> None:
    state = MissionState.start(request(0, 1, (0.5, 0.5)))
    state = MissionState(state.request, 0, now, state.battery_pct, state.visited, ())
    got = degradations_from_forecasts(state, (FailureForecast(1, ttf, k, now), None))
    assert got == (Degradation(now + ttf, k), None)


def test_prediction_count_must_match_swarm() -> None:
    state = MissionState.start(request(0, 1, (0.5, 0.5)))
    with pytest.raises(ValueError, match="2 drones"):
        degradations_from_forecasts(state, (None,))


def test_consumption_matches_energy_model() -> None:
    v = P.base_speed_m_s
    phases = (SpeedPhase(100.0, v),)
    d = Degradation(onset_s=40.0, multiplier=1.5)
    pct = phases_consumption_pct(P, 0.5, phases, 0.0, d)
    joules = flight_energy_j(power_w(P, v, 0.5), 100.0, 40.0, 1.5)
    assert pct == pytest.approx(100.0 * joules / P.battery_capacity_j)
    # a failure that began before take-off degrades the whole flight
    full = phases_consumption_pct(P, 0.5, phases, 50.0, d)
    healthy = phases_consumption_pct(P, 0.5, phases, 0.0, None)
    assert full == pytest.approx(1.5 * healthy)


def test_depletion_time_is_where_battery_hits_zero() -> None:
    v = P.base_speed_m_s
    phases = (SpeedPhase(200.0, v), SpeedPhase(400.0, P.max_speed_m_s))
    d = Degradation(onset_s=100.0, multiplier=2.0)
    t0 = depletion_time_s(P, 2.5, 30.0, phases, 0.0, d)
    assert t0 is not None
    cut: list[SpeedPhase] = []
    left = t0
    for p in phases:
        cut.append(SpeedPhase(min(left, p.duration_s), p.speed_m_s))
        left -= p.duration_s
        if left <= 0:
            break
    assert phases_consumption_pct(P, 2.5, cut, 0.0, d) == pytest.approx(30.0, rel=1e-6)
    assert depletion_time_s(P, 0.1, 100.0, phases[:1], 0.0, None) is None


def test_node_time_is_the_flight_core_node_time() -> None:
    battery = [40.0, 55.0, 70.0]
    for pads in (1, 2, 5):
        assert node_time(P, battery, pads).total_s == pytest.approx(node_time_s(P, battery, pads))
    nt = node_time(P, battery, 1)
    assert nt.pad_wait_s > 0.0


def test_phases_for_two_phase_profile() -> None:
    ph = phases_for(3000.0, 30.0, switch_s=20.0, base_m_s=29.0)
    assert ph[0] == SpeedPhase(20.0, 29.0)
    assert sum(p.distance_m for p in ph) == pytest.approx(3000.0)
    # a switch beyond the flight is the base speed throughout
    only = phases_for(1000.0, 30.0, switch_s=100.0, base_m_s=29.0)
    assert len(only) == 1 and only[0].speed_m_s == 29.0


def test_estimates_and_bounds() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    fm = FlightModel(net, P)
    payloads = (0.5, 0.5)
    assert fm.remaining_estimate_s(3, 3, payloads) == 0.0
    lb = fm.remaining_lb_s(0, 3, payloads)
    est = fm.remaining_estimate_s(0, 3, payloads)
    assert 0.0 < lb < est
    assert est > 6000.0 / P.base_speed_m_s  # includes stops
    assert fm.max_range_m((2.5,)) < fm.max_range_m((0.1,))


def test_after_leg_recharges_except_at_destination() -> None:
    net = line_network((2000.0, 2000.0))
    fm = FlightModel(net, P)
    state = MissionState.start(request(0, 2, (0.5, 1.0)))
    ph = phases_for(2000.0, P.base_speed_m_s)
    leg = fm.build_leg(state, (0, 1), 2000.0, ph, (None, None), Decision.MAINTAIN, "t")
    s1 = state.after_leg(leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct)
    assert s1.node_id == 1 and s1.battery_pct == (100.0, 100.0)
    assert s1.time_s == pytest.approx(leg.travel_s + leg.expected_node_s)
    leg2 = fm.build_leg(s1, (1, 2), 2000.0, ph, (None, None), Decision.MAINTAIN, "t")
    assert leg2.expected_node_s == 0.0
    s2 = s1.after_leg(leg2, leg2.expected_arrival_s, 0.0, leg2.expected_battery_pct)
    assert s2.at_destination and s2.battery_pct == leg2.expected_battery_pct
    assert s2.visited == (0, 1, 2)
