"""The fleet day: shared pads first come first served vs reserved, parity with one swarm."""

from __future__ import annotations

import itertools

import pytest

from companion.core.compose import HeuristicComposer, make_composer
from companion.core.energy import PAPER_PROFILE as P
from companion.core.fleet.arrivals import Order, arrival_times_s
from companion.core.fleet.reservations import ReservationTable
from companion.core.fleet.sim import FleetConfig, FleetResult, run_fleet
from companion.core.model import DeliveryWindow, Request
from companion.core.requests import RequestParams, generate_requests
from companion.core.sim import FailureModel, ScenarioPredictor, draw_scenario, run_mission
from companion.core.skyway import SkywayNetwork, SkywayNode, default_network, offset_deg
from tests.companion.core.compose.nets import line_network


def _diamond(pads: int = 1) -> SkywayNetwork:
    """0 -> {1 (north), 2 (south)} -> 3, equal lengths, ``pads`` at the middle nodes."""
    pts = [(0.0, 0.0), (1500.0, 1500.0), (-1500.0, 1500.0), (0.0, 3000.0)]
    n_pads = [5, pads, pads, 5]
    nodes = tuple(
        SkywayNode(i, *offset_deg(40.75, -73.98, n, e), n_pads[i]) for i, (n, e) in enumerate(pts)
    )
    return SkywayNetwork(nodes, ((0, 1, 2100.0), (0, 2, 2100.0), (1, 3, 2100.0), (2, 3, 2100.0)))


def _twins(dst: int) -> list[Order]:
    """Two identical one-drone orders at the same instant: the same route, the same pads."""
    w = DeliveryWindow(0.0, 1e5)
    return [Order(Request(i, 0, dst, (0.5,), w), 0.0) for i in range(2)]


def _day(
    net: SkywayNetwork, orders: list[Order], pads: str, ahead: int | None = None
) -> FleetResult:
    cfg = FleetConfig(swarms=2, pads=pads, reserve_stops=ahead)
    return run_fleet(orders, [None] * len(orders), HeuristicComposer(net, P), net, P, cfg)


@pytest.mark.parametrize("ahead", [None, 1])
def test_fcfs_collides_at_the_one_pad_and_reserve_routes_around_it(ahead: int | None) -> None:
    net = _diamond(pads=1)
    fcfs = _day(net, _twins(3), "fcfs")
    a, b = fcfs.outcomes
    assert [s.node_id for s in a.stops] == [1] and [s.node_id for s in b.stops] == [1]
    assert (
        a.wait_others_s == pytest.approx(0.0, abs=1e-6) and b.wait_others_s > 100.0
    )  # a full charge
    assert b.stops[0].node_s > b.stops[0].planned_node_s + 100.0  # found out on landing
    res = _day(net, _twins(3), "reserve", ahead)
    a, b = res.outcomes
    assert [s.node_id for s in a.stops] == [1] and [s.node_id for s in b.stops] == [2]
    assert a.wait_others_s + b.wait_others_s == pytest.approx(0.0, abs=1e-6)
    assert b.delivery_s is not None and fcfs.outcomes[1].delivery_s is not None
    assert b.delivery_s < fcfs.outcomes[1].delivery_s - 100.0


def test_a_swarm_that_must_wait_knows_how_long_before_it_departs() -> None:
    net = line_network((2100.0, 2100.0), pads=1)  # no way around node 1
    res = _day(net, _twins(2), "reserve")
    b = res.outcomes[1]
    assert b.wait_others_s > 100.0
    assert b.stops[0].planned_node_s == pytest.approx(b.stops[0].node_s)
    fcfs = _day(net, _twins(2), "fcfs")
    assert fcfs.outcomes[1].delivery_s == pytest.approx(b.delivery_s)  # same wait, foreseen


def test_one_swarm_alone_flies_exactly_the_single_swarm_simulator() -> None:
    net = default_network()
    reqs = generate_requests(net, P, RequestParams(n_requests=4, seed=11))
    fm = FailureModel()
    scen = [draw_scenario(fm, r, 900.0, 11) for r in reqs]
    orders = [Order(r, 30000.0 * i) for i, r in enumerate(reqs)]  # never overlapping
    for pads in ("fcfs", "reserve"):
        comp = make_composer("heuristic", net, P)
        res = run_fleet(orders, scen, comp, net, P, FleetConfig(swarms=1, pads=pads))
        for o, r, s in zip(res.outcomes, reqs, scen, strict=True):
            alone = run_mission(comp, net, P, r, ScenarioPredictor(P, s), s.true)
            assert o.outcome == alone.outcome and o.legs == len(alone.legs)
            if alone.delivery_s is not None and o.dispatch_s is not None:
                assert o.delivery_s == pytest.approx(o.dispatch_s + alone.delivery_s)
            assert o.wait_others_s == pytest.approx(0.0, abs=1e-6)


def test_a_tiny_day_never_overbooks_a_pad_nor_a_swarm_and_is_deterministic() -> None:
    net = default_network()
    n = 40
    reqs = generate_requests(net, P, RequestParams(n_requests=n, seed=5))
    ts = arrival_times_s(n, 3600.0, 120.0, seed=5)
    orders = [Order(r, t) for r, t in zip(reqs, ts, strict=True)]
    scen = [draw_scenario(FailureModel(), r, 900.0, 5) for r in reqs]
    for pads in ("fcfs", "reserve"):
        cfg = FleetConfig(swarms=4, pads=pads, turnaround_s=60.0)
        res = run_fleet(orders, scen, make_composer("heuristic", net, P), net, P, cfg)
        again = run_fleet(orders, scen, make_composer("heuristic", net, P), net, P, cfg)
        assert res == again
        assert len(res.outcomes) == n
        check = ReservationTable(dict(res.pads_by_node))
        for r in res.reservations:
            check.reserve(r)  # raises if any instant held more pads than the node has
        busy: dict[int, list[tuple[float, float]]] = {}
        for o in res.outcomes:
            if o.swarm is not None and o.dispatch_s is not None:
                end = o.delivery_s if o.delivery_s is not None else o.dispatch_s
                busy.setdefault(o.swarm, []).append((o.dispatch_s, end))
            assert o.queue_s >= 0.0
        for spans in busy.values():
            spans.sort()
            assert all(a[1] <= b[0] for a, b in itertools.pairwise(spans))
        assert max(o.queue_s for o in res.outcomes) > 0.0  # 4 swarms are too few: orders queue
        assert all(0.0 <= u <= 1.0 for u in res.utilisation().values())


def test_bad_configs_and_requests_do_not_stop_the_day() -> None:
    with pytest.raises(ValueError, match="pads policy"):
        FleetConfig(pads="lottery")
    with pytest.raises(ValueError, match="at least one swarm"):
        FleetConfig(swarms=0)
    with pytest.raises(ValueError, match="at least one stop ahead"):
        FleetConfig(reserve_stops=0)
    net = line_network((2000.0,))
    bad = Order(Request(0, 0, 9, (0.5,), DeliveryWindow(0.0, 900.0)), 0.0)
    good = Order(Request(1, 0, 1, (0.5,), DeliveryWindow(0.0, 900.0)), 0.0)
    res = run_fleet([bad, good], [None, None], HeuristicComposer(net, P), net, P, FleetConfig(1))
    assert [o.outcome for o in res.outcomes] == ["rejected", "on_time"]
    assert res.outcomes[0].swarm is None and res.outcomes[1].swarm == 0
