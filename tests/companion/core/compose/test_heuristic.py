"""The speed heuristic's decision table, next-node rule, lookahead and greedy/baseline."""

from __future__ import annotations

import pytest

from companion.core.compose import (
    Decision,
    Degradation,
    GreedyComposer,
    HeuristicComposer,
    LookaheadComposer,
    MissionState,
    make_composer,
)
from companion.core.compose.base import FlightModel, phases_for
from companion.core.compose.heuristic import DECISION_TABLE, Cell, heuristic_speed
from companion.core.energy import PAPER_PROFILE as P
from companion.core.energy import kmh_to_m_s
from companion.core.severity import SeverityLevel
from tests.companion.core.compose.nets import line_network, request

SEG = 2000.0
FM0 = FlightModel(line_network((SEG,)), P)
T_BASE = FM0.leg_time_s(SEG, P.base_speed_m_s)  # pad to pad: about 68.6 s cruise + the phases
LEAD = FM0.before_s(P.base_speed_m_s)  # take-off to the start of the cruise


def _decide(
    onset_fraction: float,
    k: float,
    payloads: tuple[float, ...] = (0.5, 0.5),
    seg: float = SEG,
    second: Degradation | None = None,
) -> tuple[Decision, str, tuple[float, ...], tuple[float, ...]]:
    net = line_network((seg,))
    fm = FlightModel(net, P)
    state = MissionState.start(request(0, 1, payloads))
    t_base = fm.leg_time_s(seg, P.base_speed_m_s)
    degr = (Degradation(onset_fraction * t_base, k), second)[: len(payloads)]
    ch = heuristic_speed(fm, state, seg, 0.0, degr)
    return (
        ch.decision,
        ch.reason,
        tuple(round(p.speed_m_s * 3.6, 3) for p in ch.phases),
        tuple(p.duration_s for p in ch.phases),
    )


def test_table_is_complete_and_follows_the_paper() -> None:
    assert len(DECISION_TABLE) == 9
    assert all(DECISION_TABLE[(0, lvl)] is Cell.SLOW_DOWN for lvl in SeverityLevel)
    assert all(DECISION_TABLE[(i, SeverityLevel.HIGH)] is Cell.SLOW_DOWN for i in range(3))
    assert DECISION_TABLE[(2, SeverityLevel.LOW)] is Cell.SPEED_UP
    assert DECISION_TABLE[(2, SeverityLevel.MID)] is Cell.SPEED_UP


def test_no_failure_maintains_base_speed() -> None:
    net = line_network((SEG,))
    fm = FlightModel(net, P)
    state = MissionState.start(request(0, 1))
    ch = heuristic_speed(fm, state, SEG, 0.0, (None, None))
    assert ch.decision is Decision.MAINTAIN
    assert ch.phases == phases_for(SEG, P.base_speed_m_s)


def test_early_failure_slows_down_from_the_failure_time() -> None:
    decision, reason, speeds, durations = _decide(0.25, 1.2)  # DLS 1 - 1/1.2: low
    assert decision is Decision.SLOW_DOWN
    assert "first third" in reason and "DLS" in reason
    assert speeds[0] == pytest.approx(105.0) and speeds[1] < 105.0
    # the phases are timed from the start of the cruise: the switch is at the failure time
    assert durations[0] == pytest.approx(0.25 * T_BASE - LEAD)


def test_failure_during_the_take_off_slows_down_from_the_start() -> None:
    decision, _, speeds, _ = _decide(0.05, 1.2)  # onset before the cruise begins
    assert decision is Decision.SLOW_DOWN
    assert len(speeds) == 1 and speeds[0] < 105.0


def test_late_low_failure_speeds_up_to_the_fastest_feasible() -> None:
    decision, reason, speeds, _ = _decide(0.7, 1.2)
    assert decision is Decision.SPEED_UP
    assert "last third" in reason
    assert speeds[1] == pytest.approx(120.0)  # short segment: the top speed still reaches


def test_late_high_failure_slows_down() -> None:
    decision, reason, _, _ = _decide(0.7, 4.0)  # DLS 0.75: high
    assert decision is Decision.SLOW_DOWN and "is high" in reason


def test_grey_areas() -> None:
    up, _, _, _ = _decide(0.5, 1.2)  # second third, low: speed up if the batteries permit
    assert up is Decision.SPEED_UP
    keep, reason, speeds, _ = _decide(0.5, 2.0)  # second third, mid: maintain
    assert keep is Decision.MAINTAIN and "maintain" in reason
    assert len(speeds) == 1 and speeds[0] == pytest.approx(105.0)


def test_slow_down_picks_the_fastest_speed_that_still_reaches() -> None:
    # 2.5 kg cannot fly 1.65 km at base speed, healthy (take-off and landing included); the
    # heuristic slows to what reaches
    net = line_network((1650.0,))
    fm = FlightModel(net, P)
    state = MissionState.start(request(0, 1, (2.5,)))
    ch = heuristic_speed(fm, state, 1650.0, 0.0, (None,))
    assert ch.decision is Decision.SLOW_DOWN
    v = ch.phases[-1].speed_m_s
    used = fm.consumption((2.5,), ch.phases, 0.0, (None,))[0]
    assert 100.0 - used >= fm.reserve_pct
    faster = phases_for(1650.0, v + kmh_to_m_s(5.0))
    assert 100.0 - fm.consumption((2.5,), faster, 0.0, (None,))[0] < fm.reserve_pct


def test_several_failures_use_sls() -> None:
    _, reason, _, _ = _decide(0.7, 1.2, second=Degradation(0.75 * T_BASE, 4.0))
    assert "SLS" in reason


def _fly_expected(composer: HeuristicComposer, state: MissionState) -> list[tuple[int, ...]]:
    paths = []
    while not state.at_destination:
        leg = composer.next_leg(state, (None,) * len(state.battery_pct))
        paths.append(leg.path)
        state = state.after_leg(
            leg,
            state.time_s + leg.wait_before_s + leg.travel_s,
            leg.expected_node_s,
            leg.expected_battery_pct,
        )
    return paths


def test_lookahead_skips_stops_when_batteries_permit() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    state = MissionState.start(request(0, 3, (0.3, 0.3)))
    assert _fly_expected(HeuristicComposer(net, P), state) == [(0, 1), (1, 2), (2, 3)]
    assert _fly_expected(LookaheadComposer(net, P, k=1), state) == [(0, 1, 2), (2, 3)]
    assert _fly_expected(LookaheadComposer(net, P, k=2), state) == [(0, 1, 2, 3)]


def test_lookahead_stops_when_the_battery_does_not_permit() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    state = MissionState.start(request(0, 3, (2.4,)))  # heavy: about 2.6 km per charge
    legs = _fly_expected(LookaheadComposer(net, P, k=2), state)
    assert legs == [(0, 1), (1, 2), (2, 3)]


def test_greedy_always_flies_min_energy_speed() -> None:
    net = line_network((2000.0, 2000.0))
    g = GreedyComposer(net, P)
    state = MissionState.start(request(0, 2))
    leg = g.next_leg(state, (None, None))
    assert leg.decision is Decision.MIN_ENERGY
    assert all(p.speed_m_s == pytest.approx(P.min_speed_m_s) for p in leg.phases)


def test_wait_at_second_last_node_when_early() -> None:
    net = line_network((2000.0, 2000.0))
    state = MissionState.start(request(0, 2, window=(1000.0, 2000.0)))
    h = HeuristicComposer(net, P)
    leg = h.next_leg(state, (None, None))
    s1 = state.after_leg(leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct)
    last = h.next_leg(s1, (None, None))
    assert last.to_node == 2 and last.wait_before_s > 0.0
    assert last.expected_arrival_s == pytest.approx(1000.0)
    assert "wait" in last.reason


def test_next_node_avoids_visited_and_heads_for_the_destination() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    state = MissionState.start(request(1, 3))
    leg = HeuristicComposer(net, P).next_leg(state, (None, None))
    assert leg.to_node == 2  # not back to 0


def test_make_composer_names() -> None:
    net = line_network()
    for name in ("baseline", "greedy", "heuristic", "lookahead1", "lookahead3", "optimal"):
        assert make_composer(name, net, P).name == name
    with pytest.raises(ValueError, match="unknown approach"):
        make_composer("nope", net, P)
