"""How usable a skyway network is for a drone: range, detours, unservable requests, warnings.

A network is *degenerate* for a drone profile when its segments do not fit the drone: segments
longer than the loaded drone's nonstop range (the planner's own range, landing reserve and leg
phases included: :meth:`companion.core.compose.base.FlightModel.max_range_m`), flights that
detour far from the straight line, or requests that no route can serve. :func:`assess` measures
it; :func:`degeneracy_warnings` turns it into one-line warnings.

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> q = assess(default_network(), PAPER_PROFILE, n_requests=200)
>>> q.nodes, q.segments_beyond_range
(208, 0)
>>> degeneracy_warnings(q)
[]
"""

from __future__ import annotations

import heapq
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, replace

import networkx as nx

from companion.core.compose.base import FlightModel
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.model import Request
from companion.core.requests import RequestParams, generate_requests
from companion.core.skyway import BuildParams, SkywayNetwork, build_skyway

DEFAULT_RANGE_PAYLOAD_KG = 1.5
"""Payload whose range caps the segments by default: the heaviest the paper profile carries
across the paper's longest segment (3.5 km; range 3.64 km at 1.5 kg, 2.58 km at 2 kg)."""

MAX_MEAN_DETOUR = 2.0
"""Warn when flights between nodes are on average this much longer than the straight line
(Manhattan's committed network: 1.62, most of it between near nodes the band keeps apart)."""

MAX_UNSERVABLE_PCT = 1.0
"""Warn when more than this share of the default requests cannot be served at all."""


def drone_range_m(
    profile: DroneProfile,
    payload_kg: float,
    reserve_pct: float = LANDING_RESERVE_PCT,
) -> float:
    """Longest nonstop healthy leg of one drone carrying ``payload_kg`` (the planner's rule).

    Examples
    --------
    >>> from companion.core.energy import PAPER_PROFILE
    >>> round(drone_range_m(PAPER_PROFILE, 1.5))
    3639
    """
    return _range_model(profile, reserve_pct).max_range_m((payload_kg,))


def _range_model(profile: DroneProfile, reserve_pct: float) -> FlightModel:
    from companion.core.skyway import SkywayNode

    dummy = SkywayNetwork(
        nodes=(SkywayNode(0, 0.0, 0.0, 1), SkywayNode(1, 0.0, 0.001, 1)),
        segments=((0, 1, 111.3),),
    )
    return FlightModel(dummy, profile, reserve_pct=reserve_pct)


@dataclass(frozen=True)
class NetworkQuality:
    """What :func:`assess` measured on a network for one drone profile."""

    nodes: int
    segments: int
    segment_min_m: float
    segment_mean_m: float
    segment_max_m: float
    components: int
    mean_detour: float
    """Mean over node pairs of the shortest network path over the great-circle distance."""
    max_detour: float
    range_payload_kg: float
    range_m: float
    """Healthy nonstop range at ``range_payload_kg`` (landing reserve and phases included)."""
    segments_beyond_range: int
    requests: int
    unservable_requests: int
    """Requests no route serves: unreachable, or some segment of every route is beyond the
    range of the most loaded drone (what the simulator rejects)."""

    @property
    def unservable_pct(self) -> float:
        """Share of unservable requests, percent."""
        return 100.0 * self.unservable_requests / self.requests if self.requests else 0.0


def detour_ratios(net: SkywayNetwork, max_sources: int = 256) -> list[float]:
    """Shortest path over straight line for node pairs (all pairs up to ``max_sources`` nodes,
    else pairs from ``max_sources`` evenly spread sources)."""
    ids = sorted(n.node_id for n in net.nodes)
    step = max(1, math.ceil(len(ids) / max_sources))
    out: list[float] = []
    g = net.graph
    for src in ids[::step]:
        dist = nx.single_source_dijkstra_path_length(g, src, weight="length_m")
        for dst, d in dist.items():
            if dst <= src and step == 1:
                continue
            line = net.straight_line_m(src, dst)
            if dst != src and line > 1.0:
                out.append(float(d) / line)
    return out


def bottleneck_m(net: SkywayNetwork, source: int) -> dict[int, float]:
    """Per reachable node, the least possible longest segment on a route from ``source``
    (minimax path; a drone whose range covers it can reach the node, recharging at stops)."""
    best: dict[int, float] = {source: 0.0}
    heap: list[tuple[float, int]] = [(0.0, source)]
    done: set[int] = set()
    g = net.graph
    while heap:
        b, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for w, data in g.adj[u].items():
            nb = max(b, float(data["length_m"]))
            if nb < best.get(w, math.inf):
                best[w] = nb
                heapq.heappush(heap, (nb, w))
    return best


def unservable(
    net: SkywayNetwork,
    profile: DroneProfile,
    requests: Sequence[Request],
    reserve_pct: float = LANDING_RESERVE_PCT,
) -> list[int]:
    """Ids of the requests no route can serve within the most loaded drone's healthy range."""
    fm = _range_model(profile, reserve_pct)
    cache: dict[int, dict[int, float]] = {}
    bad: list[int] = []
    for r in requests:
        if r.source_node not in cache:
            cache[r.source_node] = bottleneck_m(net, r.source_node)
        need = cache[r.source_node].get(r.destination_node, math.inf)
        if need > fm.max_range_m(r.packages_kg):
            bad.append(r.request_id)
    return bad


def assess(
    net: SkywayNetwork,
    profile: DroneProfile,
    payload_kg: float = DEFAULT_RANGE_PAYLOAD_KG,
    n_requests: int = 1700,
    reserve_pct: float = LANDING_RESERVE_PCT,
) -> NetworkQuality:
    """Measure ``net`` for ``profile``: segment lengths, detours, segments beyond the range at
    ``payload_kg``, and the default requests (:func:`generate_requests`) no route serves."""
    lengths = [s[2] for s in net.segments] or [0.0]
    ratios = detour_ratios(net) or [1.0]
    reach = drone_range_m(profile, payload_kg, reserve_pct)
    reqs = (
        generate_requests(net, profile, RequestParams(n_requests=n_requests))
        if len(net.nodes) >= 2
        else []
    )
    return NetworkQuality(
        nodes=len(net.nodes),
        segments=len(net.segments),
        segment_min_m=min(lengths),
        segment_mean_m=statistics.fmean(lengths),
        segment_max_m=max(lengths),
        components=nx.number_connected_components(net.graph),
        mean_detour=statistics.fmean(ratios),
        max_detour=max(ratios),
        range_payload_kg=payload_kg,
        range_m=reach,
        segments_beyond_range=sum(1 for x in lengths if x > reach),
        requests=len(reqs),
        unservable_requests=len(unservable(net, profile, reqs, reserve_pct)),
    )


def degeneracy_warnings(
    q: NetworkQuality,
    max_mean_detour: float = MAX_MEAN_DETOUR,
    max_unservable_pct: float = MAX_UNSERVABLE_PCT,
) -> list[str]:
    """One line per way the network does not fit the drone (empty when it does)."""
    out: list[str] = []
    if q.components > 1:
        out.append(f"the network falls apart into {q.components} disconnected parts")
    if q.segments_beyond_range:
        out.append(
            f"{q.segments_beyond_range} of {q.segments} segments (up to {q.segment_max_m:.0f} m) "
            f"are beyond the drone's {q.range_m:.0f} m range at {q.range_payload_kg:g} kg"
        )
    if q.mean_detour > max_mean_detour:
        out.append(
            f"flights between nodes detour {q.mean_detour:.2f}x the straight line on average "
            f"(up to {q.max_detour:.1f}x; threshold {max_mean_detour:g}x)"
        )
    if q.unservable_pct > max_unservable_pct:
        out.append(
            f"{q.unservable_requests} of {q.requests} default requests "
            f"({q.unservable_pct:.1f} %) cannot be served: no route within the loaded "
            "drone's range"
        )
    return out


LOWER_BAND_STEPS = (1.0, 2.0 / 3.0, 1.0 / 3.0, 0.0)
"""Factors tried on the band's lower end when flights detour too much (see :func:`auto_build`)."""


@dataclass(frozen=True)
class AutoBuild:
    """What :func:`auto_build` built and why."""

    network: SkywayNetwork
    params: BuildParams
    quality: NetworkQuality
    steps: tuple[str, ...]
    """One line per adaptation made (empty when the given parameters were kept)."""
    warnings: tuple[str, ...]
    """:func:`degeneracy_warnings` of the final network."""


def auto_build(
    street: nx.Graph,
    params: BuildParams,
    profile: DroneProfile,
    payload_kg: float = DEFAULT_RANGE_PAYLOAD_KG,
    reserve_pct: float = LANDING_RESERVE_PCT,
    n_requests: int = 1700,
) -> AutoBuild:
    """Build with the segment band adapted to the city and the drone.

    The rule, in order (each step only when the one before leaves the network degenerate):

    1. Cap the band's upper end at the drone's range at ``payload_kg`` (planner's reserve and
       leg phases included), and its lower end at 3/7 of the upper (the paper's 1.5/3.5 km).
    2. If a segment is still beyond that range (islands of the uniform sample joined by long
       links), sample ``connected``: every node within the band's upper end of another.
    3. If flights detour more than :data:`MAX_MEAN_DETOUR` on average (a city small next to
       the band), lower the band's lower end by :data:`LOWER_BAND_STEPS` and keep the first
       that passes (else the last).

    With the paper's parameters on Manhattan none of them applies (the committed network).
    """
    reach = drone_range_m(profile, payload_kg, reserve_pct)
    steps: list[str] = []
    p = params
    hi = min(p.max_segment_m, math.floor(reach))
    if hi < p.max_segment_m:
        lo = min(p.min_segment_m, round(hi * 3.0 / 7.0))
        steps.append(
            f"segment band {p.min_segment_m:.0f}-{p.max_segment_m:.0f} m capped to "
            f"{lo:.0f}-{hi:.0f} m by the drone's {reach:.0f} m range at {payload_kg:g} kg"
        )
        p = replace(p, min_segment_m=lo, max_segment_m=hi)

    def measure(bp: BuildParams) -> tuple[SkywayNetwork, NetworkQuality]:
        net = build_skyway(street, bp)
        return net, assess(net, profile, payload_kg, n_requests, reserve_pct)

    net, q = measure(p)
    if q.segments_beyond_range and p.sampling == "uniform":
        steps.append(
            f"uniform sample had {q.segments_beyond_range} segments beyond the range (up to "
            f"{q.segment_max_m:.0f} m): nodes sampled connected (each within "
            f"{p.max_segment_m:.0f} m of another)"
        )
        p = replace(p, sampling="connected")
        net, q = measure(p)
    if q.mean_detour > MAX_MEAN_DETOUR:
        base_lo = p.min_segment_m
        before = q.mean_detour
        for f in LOWER_BAND_STEPS[1:]:
            cand = replace(p, min_segment_m=round(base_lo * f))
            cnet, cq = measure(cand)
            p, net, q = cand, cnet, cq
            if cq.mean_detour <= MAX_MEAN_DETOUR:
                break
        steps.append(
            f"mean detour {before:.2f}x over {MAX_MEAN_DETOUR:g}x: band's lower end "
            f"{base_lo:.0f} -> {p.min_segment_m:.0f} m (mean detour now {q.mean_detour:.2f}x)"
        )
    return AutoBuild(net, p, q, tuple(steps), tuple(degeneracy_warnings(q)))
