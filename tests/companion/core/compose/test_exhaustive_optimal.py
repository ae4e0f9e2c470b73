"""Exhaustive (top-k paths) and the optimal label-setting composer."""

from __future__ import annotations

import itertools

import pytest

from companion.core.compose import (
    CompositionError,
    ExhaustiveComposer,
    MissionState,
    NoFailurePredictor,
    OptimalComposer,
    expected_route,
)
from companion.core.compose.base import Degradation
from companion.core.energy import PAPER_PROFILE as P
from companion.core.requests import RequestParams, generate_requests, nominal_delivery_s
from companion.core.sim import FailureModel, ScenarioPredictor, draw_scenario, run_mission
from companion.core.skyway import SkywayNetwork, SkywayNode, default_network, offset_deg
from tests.companion.core.compose.nets import line_network, request


def _diamond(pads_b: int, pads_c: int) -> SkywayNetwork:
    """0 -> {1 (north), 2 (south)} -> 3, equal lengths; only the pads differ."""
    pts = [(0.0, 0.0), (1500.0, 1500.0), (-1500.0, 1500.0), (0.0, 3000.0)]
    pads = [5, pads_b, pads_c, 5]
    nodes = tuple(
        SkywayNode(i, *offset_deg(40.75, -73.98, n, e), pads[i]) for i, (n, e) in enumerate(pts)
    )
    segs = ((0, 1, 2100.0), (0, 2, 2100.0), (1, 3, 2100.0), (2, 3, 2100.0))
    return SkywayNetwork(nodes, segs)


def test_expected_route_reaches_the_destination() -> None:
    net = _diamond(pads_b=1, pads_c=5)
    state = MissionState.start(request(0, 3, (0.4,) * 5))
    for comp in (ExhaustiveComposer(net, P), OptimalComposer(net, P)):
        legs = expected_route(comp, NoFailurePredictor(), state)
        assert legs[0].from_node == 0 and legs[-1].to_node == 3
        assert all(a.to_node == b.from_node for a, b in itertools.pairwise(legs))


def test_exhaustive_prefers_the_route_with_more_pads() -> None:
    net = _diamond(pads_b=1, pads_c=5)
    ex = ExhaustiveComposer(net, P)
    state = MissionState.start(request(0, 3, (0.4, 0.4, 0.4, 0.4, 0.4)))
    leg = ex.next_leg(state, (None,) * 5)
    assert leg.to_node == 2 and leg.planned_route == (3,)


def test_exhaustive_follows_its_route_at_later_nodes() -> None:
    net = _diamond(pads_b=1, pads_c=5)
    ex = ExhaustiveComposer(net, P)
    state = MissionState.start(request(0, 3, (0.4,) * 5))
    leg = ex.next_leg(state, (None,) * 5)
    s1 = state.after_leg(leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct)
    assert s1.planned_route == (3,)
    assert ex.next_leg(s1, (None,) * 5).to_node == 3


def test_composers_refuse_a_swarm_at_its_destination() -> None:
    net = line_network()
    state = MissionState(request(0, 1), 1, 10.0, (90.0, 90.0), (0, 1))
    for c in (ExhaustiveComposer(net, P), OptimalComposer(net, P)):
        with pytest.raises(CompositionError):
            c.next_leg(state, (None, None))


def test_optimal_flies_nonstop_when_it_can() -> None:
    net = line_network((2000.0, 2000.0, 2000.0))
    leg = OptimalComposer(net, P).next_leg(MissionState.start(request(0, 3, (0.3,))), (None,))
    assert leg.path == (0, 1, 2, 3) and leg.feasible


def test_optimal_falls_back_when_nothing_is_feasible() -> None:
    net = line_network((2000.0,))
    state = MissionState.start(request(0, 1, (0.5,)))
    doomed = (Degradation(0.0, 50.0),)  # predicted to burn the battery 50 times faster
    from companion.core.forecast import FailureForecast

    pred = (FailureForecast(1, doomed[0].onset_s, doomed[0].multiplier, 0.0),)
    leg = OptimalComposer(net, P).next_leg(state, pred)
    assert not leg.feasible and leg.to_node == 1


def test_optimal_never_later_than_exhaustive_with_exact_predictions() -> None:
    net = default_network()
    reqs = generate_requests(net, P, RequestParams(n_requests=14, seed=11))
    model = FailureModel(failure_prob=1.0).exact()
    opt, ex = OptimalComposer(net, P), ExhaustiveComposer(net, P, top_k=30)
    compared = 0
    for req in reqs:
        path = net.shortest_path(req.source_node, req.destination_node)
        nominal = nominal_delivery_s(net, P, path, req.packages_kg)
        scen = draw_scenario(model, req, nominal, seed=5)
        ro = run_mission(opt, net, P, req, ScenarioPredictor(P, scen), scen.true)
        rx = run_mission(ex, net, P, req, ScenarioPredictor(P, scen), scen.true)
        if ro.success and rx.success:
            assert ro.delivery_s is not None and rx.delivery_s is not None
            assert ro.delivery_s <= rx.delivery_s + 0.5, req
            compared += 1
        # exact predictions: every leg the optimal flies keeps the reserve in truth too
        if rx.success:
            assert ro.success, (req, ro.reason)
    assert compared >= 10


def test_optimal_not_later_where_exhaustive_flies_below_the_reserve() -> None:
    """Requests of the full experiment (seed 1700) where exhaustive flies legs predicted to land
    below the reserve and the optimal used to refuse them (436: 4159 s against 1955 s), plus
    neighbours; exact predictions, so each plan is flown as expected."""
    net = default_network()
    reqs = generate_requests(net, P, RequestParams(n_requests=700, seed=1700))
    model = FailureModel().exact()
    opt, ex = OptimalComposer(net, P), ExhaustiveComposer(net, P)
    safe_only = OptimalComposer(net, P, below_reserve="never")
    risky = 0
    for req in (r for r in reqs if r.request_id in (436, 437, 575, 576, 693, 694)):
        path = net.shortest_path(req.source_node, req.destination_node)
        scen = draw_scenario(model, req, nominal_delivery_s(net, P, path, req.packages_kg), 1700)
        ro = run_mission(opt, net, P, req, ScenarioPredictor(P, scen), scen.true)
        rx = run_mission(ex, net, P, req, ScenarioPredictor(P, scen), scen.true)
        rs = run_mission(safe_only, net, P, req, ScenarioPredictor(P, scen), scen.true)
        assert rx.success and ro.success and rs.success, req
        assert ro.delivery_s is not None and rx.delivery_s is not None
        assert ro.delivery_s <= rx.delivery_s + 0.5, req
        assert rs.delivery_s is not None and ro.delivery_s <= rs.delivery_s + 0.5, req
        # below the reserve only over one segment, and only where nothing keeps the reserve
        for leg in ro.legs:
            if not leg.feasible:
                risky += 1
                assert len(leg.path) == 2 and min(leg.expected_battery_pct) >= 0.0
        assert all(leg.feasible for leg in rs.legs)
    assert risky >= 1


def test_optimal_rejects_an_unknown_below_reserve_rule() -> None:
    with pytest.raises(ValueError):
        OptimalComposer(line_network(), P, below_reserve="sometimes")
