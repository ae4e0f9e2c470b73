"""The range graph's bound of the optimal composer (issue 16): admissible, tighter than distance."""

from __future__ import annotations

import numpy as np

from companion.core.compose import MissionState, OptimalComposer
from companion.core.compose.base import Degradation
from companion.core.compose.optimal_bounds import fewest_legs, longest_leg_m, remaining_lb_s
from companion.core.energy import PAPER_PROFILE as P
from companion.core.requests import RequestParams, generate_requests
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import default_network


def _rates(comp: OptimalComposer, payloads: tuple[float, ...]) -> np.ndarray:
    return np.array(
        [[consumption_pct_per_s(P, float(v), p) for p in payloads] for v in comp._speeds]
    )


def test_bound_never_exceeds_the_optimal_plans_delivery_healthy_or_degraded() -> None:
    net = default_network()
    comp = OptimalComposer(net, P)
    reqs = generate_requests(net, P, RequestParams(n_requests=25, seed=5))
    checked = 0
    for req in reqs:
        state = MissionState.start(req)
        nd = len(req.packages_kg)
        dst = comp._t.index[req.destination_node]
        src = comp._t.index[req.source_node]
        rates, blocks = _rates(comp, req.packages_kg), comp._phase_blocks(req.packages_kg)
        for mult in (1.0, 1.25):
            # an onset at take-off: every block of the first drone is degraded (steady regime)
            degr = (Degradation(0.0, mult), *((None,) * (nd - 1)))
            km1 = np.array([mult - 1.0] + [0.0] * (nd - 1))
            plan = comp.plan(state, degr)
            if plan is None:
                continue
            h = comp._range_bound(dst, req.packages_kg, True, km1, rates, blocks)
            assert h[src] <= comp.last_arrival_s - state.time_s + 1e-6
            checked += 1
    assert checked >= 30


def test_bound_counts_whole_stops_where_the_distance_bound_cannot() -> None:
    comp = OptimalComposer(default_network(), P)
    payloads = (1.5, 2.5)
    rates, blocks = _rates(comp, payloads), comp._phase_blocks(payloads)
    kappa = P.battery_capacity_j / P.charger_power_w / 100.0
    dst = 0
    usable = 100.0 - comp.fm.reserve_pct
    legs = fewest_legs(comp._t.dist, dst, longest_leg_m(comp._speeds, rates, *blocks[1::2], usable))
    old = remaining_lb_s(comp._t.dist[:, dst], comp._speeds, rates, *blocks, kappa, usable, legs)
    new = comp._range_bound(dst, payloads, False, np.zeros(2), rates, blocks)
    assert new[dst] == 0.0
    assert np.all(np.isinf(old) <= np.isinf(new))  # (unreachable stays unreachable)
    finite = np.isfinite(new) & (old > 0.0)
    assert finite.sum() > 10
    assert float(new[finite].sum()) > float(old[finite].sum())
