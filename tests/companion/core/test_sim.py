"""The offline simulator: true vs predicted failures, hard failures, bad requests, live parity."""

from __future__ import annotations

import pytest

from companion.core.compose import (
    HeuristicComposer,
    LookaheadComposer,
    MissionState,
    NoFailurePredictor,
    OptimalComposer,
)
from companion.core.compose.base import Composer, Degradation
from companion.core.energy import PAPER_PROFILE as P
from companion.core.model import DeliveryWindow, Request
from companion.core.requests import RequestParams, generate_requests
from companion.core.sim import (
    FailureModel,
    FailureScenario,
    ScenarioPredictor,
    check_request,
    draw_scenario,
    fly_leg,
    run_mission,
)
from companion.core.skyway import SkywayNetwork, SkywayNode, default_network
from tests.companion.core.compose.nets import line_network, request


def test_truth_equal_to_prediction_flies_as_expected() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    req = request(0, 3, (0.5, 1.0))
    true = (Degradation(50.0, 1.6), None)
    scen = FailureScenario(true, true)
    res = run_mission(HeuristicComposer(net, P), net, P, req, ScenarioPredictor(P, scen), true)
    assert res.success and res.on_time and res.outcome == "on_time"
    state = MissionState.start(req)
    for leg in res.legs:
        out = fly_leg(P, net, state, leg, true)
        assert out.battery_pct == pytest.approx(leg.expected_battery_pct)
        state = state.after_leg(leg, out.arrival_s, out.node.total_s, out.battery_pct)
    assert res.delivery_s == pytest.approx(state.time_s)


def test_missed_severe_failure_is_a_hard_failure() -> None:
    net = line_network((2500.0,))
    req = request(0, 1, (2.0,))
    true = (Degradation(0.0, 3.0),)
    res = run_mission(HeuristicComposer(net, P), net, P, req, NoFailurePredictor(), true)
    assert not res.success and res.outcome == "hard_failure"
    assert "battery depleted" in res.reason and res.delivery_s is None


def test_predicted_failure_makes_the_swarm_slow_down_and_survive() -> None:
    net = line_network((1500.0,))  # 1.5 kg, failing from take-off: only the slow speeds reach
    req = request(0, 1, (1.5,))
    true = (Degradation(5.0, 1.9),)
    blind = run_mission(HeuristicComposer(net, P), net, P, req, NoFailurePredictor(), true)
    seen = FailureScenario(true, true)
    aware = run_mission(HeuristicComposer(net, P), net, P, req, ScenarioPredictor(P, seen), true)
    assert not blind.success
    assert aware.success and aware.legs[0].phases[-1].speed_m_s < P.base_speed_m_s


def test_late_and_early_outcomes() -> None:
    net = line_network((2000.0,))
    late = request(0, 1, window=(0.0, 10.0))
    res = run_mission(HeuristicComposer(net, P), net, P, late, NoFailurePredictor(), (None, None))
    assert res.success and not res.on_time and res.outcome == "late"


def _disconnected() -> SkywayNetwork:
    nodes = tuple(SkywayNode(i, 40.7 + i * 0.01, -74.0, 2) for i in range(4))
    return SkywayNetwork(nodes, ((0, 1, 2000.0), (2, 3, 2000.0)))


def test_bad_requests_fail_with_a_reason_and_the_run_goes_on() -> None:
    net = _disconnected()
    h = HeuristicComposer(net, P)
    cases = {
        "unreachable": request(0, 3),
        "over": request(0, 1, (1.5, 1.5)),
        "past": Request(9, 0, 1, (0.5,), DeliveryWindow(-100.0, -10.0)),
        "range": Request(8, 0, 1, (2.5,), DeliveryWindow(0.0, 1e4)),
    }
    long_net = line_network((3400.0,))
    for name, req in cases.items():
        n = len(req.packages_kg)
        use = long_net if name == "range" else net
        comp = HeuristicComposer(use, P) if name == "range" else h
        res = run_mission(comp, use, P, req, NoFailurePredictor(), (None,) * n)
        assert not res.success and res.outcome == "rejected", name
        assert res.reason
    assert "unreachable" in (check_request(net, P, cases["unreachable"]) or "")
    assert "already past" in (check_request(net, P, cases["past"]) or "")
    assert "cannot carry" in (check_request(long_net, P, cases["range"]) or "")


def test_scenario_predictor_observes_and_withdraws() -> None:
    req = request(0, 1, (0.5, 0.5, 0.5))
    true = (Degradation(100.0, 1.5), None, Degradation(500.0, 1.3))
    pred = (Degradation(300.0, 1.2), Degradation(50.0, 1.4), None)
    sp = ScenarioPredictor(P, FailureScenario(true, pred))
    s0 = MissionState.start(req)
    assert sp.degradations(s0) == pred
    s1 = MissionState(req, 0, 200.0, (100.0,) * 3, (0,))
    # drone 1 observed exactly; drone 2's false alarm passed unobserved; drone 3 still missed
    assert sp.degradations(s1) == (true[0], None, None)
    s2 = MissionState(req, 0, 600.0, (100.0,) * 3, (0,))
    assert sp.degradations(s2) == (true[0], None, true[2])
    f1 = sp.predict(s1)
    assert f1[1] is None and f1[2] is None and f1[0] is not None
    assert (f1[0].ttf_s, f1[0].multiplier, f1[0].made_at_vehicle_s) == (0.0, 1.5, 200.0)
    f2 = sp.predict(s0)[0]  # predicted, not yet begun: the time to it, the predicted multiplier
    assert f2 is not None and (f2.ttf_s, f2.multiplier) == (300.0, 1.2)


def test_scenarios_are_seeded_and_order_independent() -> None:
    net = default_network()
    reqs = generate_requests(net, P, RequestParams(n_requests=20, seed=3))
    model = FailureModel()
    a = [draw_scenario(model, r, 1000.0, 7) for r in reqs]
    b = [draw_scenario(model, r, 1000.0, 7) for r in reversed(reqs)][::-1]
    assert a == b
    assert a != [draw_scenario(model, r, 1000.0, 8) for r in reqs]
    exact = model.exact()
    for r in reqs:
        s = draw_scenario(exact, r, 1000.0, 7)
        assert s.true == s.predicted
    with pytest.raises(ValueError):
        FailureModel(miss_prob=1.5)


def _live_loop(
    composer: Composer, net: SkywayNetwork, req: Request, sp: ScenarioPredictor
) -> list[object]:
    """What the live leader does: predict, ask for a leg, fly it, land, recharge, repeat."""
    state = MissionState.start(req)
    legs: list[object] = []
    while not state.at_destination:
        leg = composer.next_leg(state, sp.predict(state))
        legs.append(leg)
        out = fly_leg(P, net, state, leg, sp.scenario.true)  # stands in for the real flight
        if out.hard_failure:
            break
        state = state.after_leg(leg, out.arrival_s, out.node.total_s, out.battery_pct)
    return legs


def test_live_loop_and_offline_sim_take_the_same_decisions() -> None:
    net = default_network()
    reqs = generate_requests(net, P, RequestParams(n_requests=6, seed=21))
    model = FailureModel(failure_prob=1.0)
    for req in reqs:
        scen = draw_scenario(model, req, 1500.0, 2)
        for comp in (LookaheadComposer(net, P, 1), OptimalComposer(net, P)):
            sp = ScenarioPredictor(P, scen)
            offline = run_mission(comp, net, P, req, sp, scen.true)
            assert list(offline.legs) == _live_loop(comp, net, req, sp)
