"""The flat cost-to-go search (issue 16) returns exactly the floats of the old networkx one."""

from __future__ import annotations

import heapq
import math
import random

import pytest

from companion.core.charging import schedule_charging
from companion.core.compose.base import FlightModel
from companion.core.compose.cost_to_go import backward_graph
from companion.core.energy import PAPER_PROFILE
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import SkywayNetwork, default_network, make_network
from tests.companion.core.compose.optimal_fixture import network, quanzhou_path

P = PAPER_PROFILE


def _old_cost_to_go(fm: FlightModel, dest: int, payloads: tuple[float, ...]) -> dict[int, float]:
    """``FlightModel._cost_to_go`` as it was before issue 16 (commit 017f804), verbatim."""
    vb = fm.base_m_s
    kappa = fm.profile.battery_capacity_j / fm.profile.charger_power_w / 100.0
    per_m = [consumption_pct_per_s(fm.profile, vb, p) / vb * kappa for p in payloads]
    per_leg = [fm._overhead_pct(p, vb) * kappa for p in payloads]
    pads = {n.node_id: n.pads for n in fm.net.nodes}
    counts = sorted(set(pads.values()))
    makespan_per_m = {k: schedule_charging(per_m, k).makespan_s for k in counts}
    makespan_per_leg = {k: schedule_charging(per_leg, k).makespan_s for k in counts}
    node_per_m = {n: makespan_per_m[k] for n, k in pads.items()}
    node_per_leg = {n: makespan_per_leg[k] for n, k in pads.items()}
    leg_fixed = fm.overhead_s(vb, vb)
    dist: dict[int, float] = {dest: 0.0}
    heap = [(0.0, dest)]
    done: set[int] = set()
    adj = fm.net.graph.adj
    while heap:
        c, y = heapq.heappop(heap)
        if y in done:
            continue
        done.add(y)
        stop_per_m = 0.0 if y == dest else node_per_m[y]
        stop_fixed = leg_fixed + (0.0 if y == dest else node_per_leg[y])
        for x, data in adj[y].items():
            length = data["length_m"]
            cx = c + length / vb + stop_fixed + length * stop_per_m
            if cx < dist.get(x, math.inf):
                dist[x] = cx
                heapq.heappush(heap, (cx, x))
    return dist


def _grid(n: int = 8, pads_cycle: int = 4) -> SkywayNetwork:
    """A square grid of equal segments (many equally short paths: ties everywhere)."""
    nodes = [
        (i * n + j, 40.7 + 0.008 * i, -74.0 + 0.0085 * j, 1 + (i + j) % pads_cycle)
        for i in range(n)
        for j in range(n)
    ]
    segs = [(i * n + j, i * n + j + 1, 1000.0) for i in range(n) for j in range(n - 1)]
    segs += [(i * n + j, (i + 1) * n + j, 1000.0) for i in range(n - 1) for j in range(n)]
    return make_network(nodes, segs)


def _assert_same(net: SkywayNetwork, n_cases: int, seed: int) -> None:
    rng = random.Random(seed)
    fm = FlightModel(net, P)
    ids = [n.node_id for n in net.nodes]
    for _ in range(n_cases):
        dest = rng.choice(ids)
        payloads = tuple(round(rng.uniform(0.1, 0.5), 2) for _ in range(rng.randint(1, 5)))
        old = _old_cost_to_go(fm, dest, payloads)
        got = {v: fm.remaining_estimate_s(v, dest, payloads) for v in ids}
        assert {v: c for v, c in got.items() if math.isfinite(c)} == old  # exact floats


def test_same_floats_as_the_old_search_on_a_tied_grid() -> None:
    _assert_same(_grid(), 10, seed=1)


def test_same_floats_as_the_old_search_on_the_default_network() -> None:
    _assert_same(default_network(), 10, seed=2)


def test_same_floats_as_the_old_search_on_quanzhou() -> None:
    if not quanzhou_path().is_file():
        pytest.skip("../shared/data not present")
    _assert_same(network("quanzhou208"), 5, seed=3)


def test_unreachable_and_unknown_nodes_are_infinite() -> None:
    net = make_network(
        [(0, 40.0, -73.0), (1, 40.01, -73.0), (2, 41.0, -73.0), (3, 41.01, -73.0)],
        [(0, 1), (2, 3)],
    )
    fm = FlightModel(net, P)
    assert math.isfinite(fm.remaining_estimate_s(0, 1, (0.5,)))
    assert fm.remaining_estimate_s(2, 1, (0.5,)) == math.inf
    assert fm.remaining_estimate_s(99, 1, (0.5,)) == math.inf
    assert fm.remaining_estimate_s(0, 99, (0.5,)) == math.inf


def test_backward_graph_is_cached_per_network_object() -> None:
    net = _grid(3)
    g = backward_graph(net)
    assert backward_graph(net) is g
    assert sorted(len(a) for a in g.adj) == [2, 2, 2, 2, 3, 3, 3, 3, 4]
