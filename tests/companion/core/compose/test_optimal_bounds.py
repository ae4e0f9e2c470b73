"""Lower bounds of the optimal composer's first pass (issue 16): admissible, consistent."""

from __future__ import annotations

import numpy as np

from companion.core.compose import MissionState, OptimalComposer
from companion.core.compose.base import Degradation
from companion.core.compose.optimal_bounds import (
    bound_levels,
    fewest_legs,
    longest_leg_m,
    remaining_lb_s,
)
from companion.core.energy import PAPER_PROFILE as P
from companion.core.requests import RequestParams, generate_requests
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import default_network


def _bound(comp: OptimalComposer, payloads: tuple[float, ...], dst: int) -> np.ndarray:
    speeds = comp._speeds
    rates = np.array([[consumption_pct_per_s(P, float(v), p) for p in payloads] for v in speeds])
    blocks = comp._phase_blocks(payloads)
    kappa = P.battery_capacity_j / P.charger_power_w / 100.0
    legs = fewest_legs(comp._t.dist, dst, longest_leg_m(speeds, rates, blocks[1], blocks[3], 100))
    return remaining_lb_s(comp._t.dist[:, dst], speeds, rates, *blocks, kappa, 100.0, legs)


def test_bound_never_exceeds_the_optimal_plans_delivery() -> None:
    net = default_network()
    comp = OptimalComposer(net, P)
    reqs = generate_requests(net, P, RequestParams(n_requests=25, seed=3))
    checked = 0
    for req in reqs:
        state = MissionState.start(req)
        plan = comp.plan(state, (None,) * len(req.packages_kg))
        if plan is None:
            continue
        dst = comp._t.index[req.destination_node]
        h = _bound(comp, req.packages_kg, dst)
        # the plan's delivery includes any wait for the window: the bound is below it
        assert h[comp._t.index[req.source_node]] <= comp.last_arrival_s + 1e-6
        checked += 1
    assert checked >= 20


def test_fewest_legs_counts_hops_within_the_leg_length() -> None:
    d = np.array([[0.0, 1.0, 2.0, 9.0], [1.0, 0.0, 1.0, 8.0], [2.0, 1.0, 0.0, 7.0], [9, 8, 7, 0]])
    assert fewest_legs(d, 0, 1.0).tolist() == [0.0, 1.0, 2.0, np.inf]
    assert fewest_legs(d, 0, 2.0).tolist() == [0.0, 1.0, 1.0, np.inf]


def test_bound_grows_with_the_distance_and_is_zero_at_the_destination() -> None:
    comp = OptimalComposer(default_network(), P)
    payloads = (0.5, 1.0)
    speeds = comp._speeds
    rates = np.array([[consumption_pct_per_s(P, float(v), p) for p in payloads] for v in speeds])
    kappa = P.battery_capacity_j / P.charger_power_w / 100.0
    d = np.array([0.0, 1000.0, 5000.0, 20000.0, np.inf])
    h = remaining_lb_s(d, speeds, rates, *comp._phase_blocks(payloads), kappa, 90.0)
    assert h[0] == 0.0 and np.isinf(h[-1])
    assert np.all(np.diff(h[:-1]) > 0.0)


def test_nodes_dead_after_the_onsets_are_left_out_without_changing_any_plan() -> None:
    net = default_network()
    pruned, full = OptimalComposer(net, P), OptimalComposer(net, P)
    full._dead_after_onsets = lambda *a, **k: None  # type: ignore[method-assign]
    reqs = generate_requests(net, P, RequestParams(n_requests=20, seed=11))
    some_dead = 0
    for req in reqs:
        state = MissionState.start(req)
        nd = len(req.packages_kg)
        for onset_s, mult in ((0.0, 3.0), (300.0, 2.5), (600.0, 1.6)):
            degr = (Degradation(onset_s, mult), *((None,) * (nd - 1)))
            a, b = pruned.plan(state, degr), full.plan(state, degr)
            assert a == b
            assert pruned.last_arrival_s == full.last_arrival_s
            rates = np.array(
                [[consumption_pct_per_s(P, float(v), p) for p in req.packages_kg]
                 for v in pruned._speeds]
            )  # fmt: skip
            km1 = np.array([mult - 1.0] + [0.0] * (nd - 1))
            onset = np.array([onset_s] + [np.inf] * (nd - 1))
            dst = pruned._t.index[req.destination_node]
            blocks = pruned._phase_blocks(req.packages_kg)
            dead = pruned._dead_after_onsets(dst, True, km1, onset, rates, blocks)
            some_dead += dead is not None
    assert some_dead > 0  # (the rule is exercised)


def test_bound_levels_give_the_row_by_row_maximum() -> None:
    rng = np.random.default_rng(4)
    n, nd = 40, 3
    healthy = rng.uniform(0.0, 1000.0, (n, nd))
    degraded = healthy + rng.uniform(0.0, 300.0, (n, nd))
    onset = np.array([500.0, np.inf, 200.0])
    degraded[:, 1] = healthy[:, 1]  # no predicted degradation: multiplier 1, the same floats
    dead = rng.random(n) < 0.2
    levels, table = bound_levels(healthy, degraded, onset, dead)
    idx = rng.integers(0, n, 200)
    take_off = np.concatenate([rng.uniform(0.0, 800.0, 197), [200.0, 500.0, np.inf]])
    # the composer's formula before the levels (issue 16, up to the fifth attempt)
    bitten = take_off[:, None] >= onset[None, :]
    want = np.where(bitten, degraded[idx], healthy[idx]).max(axis=1)
    want = np.where((take_off >= 500.0) & dead[idx], np.inf, want)
    got = table[np.searchsorted(levels, take_off, side="right"), idx]
    assert got.tobytes() == want.tobytes()
