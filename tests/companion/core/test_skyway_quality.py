"""Network quality for a drone: range, detours, unservable requests, and the adaptive band."""

from __future__ import annotations

import networkx as nx
import pytest

from companion.core.compose.base import FlightModel
from companion.core.energy import PAPER_PROFILE
from companion.core.requests import RequestParams, generate_requests
from companion.core.sim import check_request
from companion.core.skyway import (
    BuildParams,
    build_skyway,
    default_network,
    make_network,
    offset_deg,
)
from companion.core.skyway_quality import (
    MAX_MEAN_DETOUR,
    assess,
    auto_build,
    bottleneck_m,
    degeneracy_warnings,
    drone_range_m,
    unservable,
)


def grid_city(n: int, block_m: float, lat0: float = 60.16, lon0: float = 24.93) -> nx.Graph:
    """A small city: an n x n street grid."""
    g = nx.Graph()
    for i in range(n):
        for j in range(n):
            la, lo = offset_deg(lat0, lon0, i * block_m, j * block_m)
            g.add_node(f"{i},{j}", lat_deg=la, lon_deg=lo)
    for i in range(n):
        for j in range(n):
            if i + 1 < n:
                g.add_edge(f"{i},{j}", f"{i + 1},{j}", length_m=block_m)
            if j + 1 < n:
                g.add_edge(f"{i},{j}", f"{i},{j + 1}", length_m=block_m)
    return g


def test_range_is_the_planners() -> None:
    net = default_network()
    for kg in (0.0, 0.7, 1.5, 2.5):
        assert drone_range_m(PAPER_PROFILE, kg) == FlightModel(net, PAPER_PROFILE).max_range_m(
            (kg,)
        )
    assert drone_range_m(PAPER_PROFILE, 2.5) < drone_range_m(PAPER_PROFILE, 0.5)


def test_unservable_agrees_with_the_simulators_rejections() -> None:
    # a chain whose middle segment only light swarms can fly
    net = make_network(
        [(0, 60.0, 24.0), (1, 60.0, 24.05), (2, 60.0, 24.13), (3, 60.0, 24.16)],
        [(0, 1), (1, 2), (2, 3)],
    )
    reqs = generate_requests(net, PAPER_PROFILE, RequestParams(n_requests=120, seed=4))
    bad = set(unservable(net, PAPER_PROFILE, reqs))
    rejected = {r.request_id for r in reqs if check_request(net, PAPER_PROFILE, r) is not None}
    assert bad == rejected and 0 < len(bad) < len(reqs)
    assert bottleneck_m(net, 0)[3] == pytest.approx(net.segment_length_m(1, 2))


def test_default_network_is_not_degenerate() -> None:
    q = assess(default_network(), PAPER_PROFILE, n_requests=300)
    assert q.nodes == 208 and q.components == 1 and q.segments_beyond_range == 0
    assert q.unservable_requests == 0 and 1.0 < q.mean_detour < MAX_MEAN_DETOUR
    assert degeneracy_warnings(q) == []


def test_warnings_name_each_problem() -> None:
    far = make_network([(0, 60.0, 24.0), (1, 60.0, 24.3), (2, 60.3, 24.3)], [(0, 1), (1, 2)])
    q = assess(far, PAPER_PROFILE, n_requests=50)
    text = " | ".join(degeneracy_warnings(q))
    assert "2 of 2 segments" in text and "beyond the drone's" in text
    assert "50 of 50 default requests (100.0 %) cannot be served" in text


def test_small_city_gets_a_lower_band_end_and_fewer_detours() -> None:
    street = grid_city(31, 100.0)  # 3 x 3 km
    params = BuildParams(n_nodes=60, seed=3)
    fixed = assess(build_skyway(street, params), PAPER_PROFILE, n_requests=200)
    assert fixed.mean_detour > MAX_MEAN_DETOUR  # the paper's 1.5 km band on a small city
    auto = auto_build(street, params, PAPER_PROFILE, n_requests=200)
    assert auto.params.min_segment_m < params.min_segment_m
    assert auto.quality.mean_detour <= MAX_MEAN_DETOUR and auto.warnings == ()
    assert any("lower end" in s for s in auto.steps)


def test_sparse_city_is_sampled_connected_within_range() -> None:
    # two towns 12 km apart: the uniform sample is joined by a link beyond any range
    a, b = grid_city(21, 150.0), grid_city(21, 150.0, lon0=24.93 + 0.22)
    street = nx.union(a, nx.relabel_nodes(b, lambda s: "b" + s))
    street.add_edge("0,20", "b0,0", length_m=12_000.0)
    params = BuildParams(n_nodes=40, seed=1)
    before = assess(build_skyway(street, params), PAPER_PROFILE, n_requests=200)
    assert before.segments_beyond_range > 0 and before.unservable_requests > 0
    auto = auto_build(street, params, PAPER_PROFILE, n_requests=200)
    assert auto.params.sampling == "connected"
    assert auto.quality.segments_beyond_range == 0 and auto.quality.segment_max_m <= 3500.0
    assert auto.quality.unservable_requests < before.unservable_requests


def test_band_capped_by_a_short_range() -> None:
    street = grid_city(41, 100.0)
    auto = auto_build(street, BuildParams(n_nodes=40, seed=2), PAPER_PROFILE, payload_kg=2.5)
    reach = drone_range_m(PAPER_PROFILE, 2.5)
    assert auto.params.max_segment_m <= reach < 3500.0
    assert auto.params.min_segment_m == round(auto.params.max_segment_m * 3 / 7)
    assert auto.quality.segment_max_m <= reach


def test_manhattan_defaults_are_left_alone() -> None:
    from companion.paths import data_dir

    folder = data_dir() / "skyway" / "nyc_manhattan"
    if not folder.is_dir():
        pytest.skip("../shared/data not present")
    from companion.core.skyway import load_manhattan

    auto = auto_build(load_manhattan(folder), BuildParams(), PAPER_PROFILE, n_requests=300)
    assert auto.steps == () and auto.params == BuildParams()
    assert auto.network.segments == default_network().segments
