"""The optimal composer's loss bound (issue 16, the fifth attempt; ``loss_bound_s``).

``loss_bound_s=0`` flies exactly the legs the default composer flew before the option existed
(``fixtures/optimal_first_legs.json``); with a bound, in every state of those seeded runs the
bounded plan delivers within the bound of the exact one, is on time whenever the exact one is,
and has a flight below the reserve only when the exact one has one.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import pytest

from companion.core.compose.base import (
    Degradation,
    Leg,
    MissionState,
    degradations_from_forecasts,
)
from companion.core.compose.optimal import OptimalComposer
from companion.core.energy import PAPER_PROFILE
from companion.core.forecast import FailureForecast
from companion.core.model import DeliveryWindow
from companion.core.requests import RequestParams, generate_requests
from companion.core.skyway import SkywayNetwork, default_network
from tests.companion.core.compose.nets import line_network
from tests.companion.core.compose.optimal_fixture import (
    FIRST_FIXTURE,
    NETWORKS,
    digest,
    legs_digest,
    network,
    quanzhou_path,
    run_requests,
)

BOUNDS_S = (5.0, 600.0)
"""The a-priori bound (5 s) and a large one that exercises the on-time and reserve rules."""


def _skip_without_data(name: str) -> None:
    if name.startswith("quanzhou") and not quanzhou_path().is_file():
        pytest.skip("../shared/data not present")


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_zero_bound_flies_the_legs_recorded_before_the_option(name: str) -> None:
    _skip_without_data(name)
    doc: dict[str, Any] = json.loads(FIRST_FIXTURE.read_text(encoding="utf-8"))
    rec = doc["networks"][name]
    net = network(name)
    assert digest(net) == rec["digest"], "the fixture network was rebuilt differently"
    got = run_requests(OptimalComposer(net, PAPER_PROFILE, loss_bound_s=0.0), net, NETWORKS[name])
    differ = [rid for rid, h in rec["requests"].items() if legs_digest(got[rid]) != h]
    assert differ == [], f"{len(differ)} requests fly other legs: {differ[:10]}"


def _risky(plan: Sequence[tuple[int, Any]] | None) -> int:
    return 0 if plan is None else sum(bool(opt.below_reserve) for _, opt in plan)


class _ExactCheckingBounded:
    """Flies the exact composer's legs; in every state also plans with each bound and records
    where a bounded plan breaks the claim of the module docstring of ``optimal.py``."""

    name = "optimal"

    def __init__(self, net: SkywayNetwork) -> None:
        self.exact = OptimalComposer(net, PAPER_PROFILE, loss_bound_s=0.0)
        self.bounded = {d: OptimalComposer(net, PAPER_PROFILE, loss_bound_s=d) for d in BOUNDS_S}
        self.calls = 0
        self.later = 0
        self.bad: list[tuple[int, float, float, float, str]] = []

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        degr = degradations_from_forecasts(state, predictions)
        exact = self.exact.plan(state, degr)
        c_s = self.exact.last_arrival_s
        end_s = state.request.window.end_s
        for d, comp in self.bounded.items():
            got = comp.plan(state, degr)
            g_s = comp.last_arrival_s
            rid = state.request.request_id
            if (got is None) != (exact is None):
                self.bad.append((rid, d, c_s, g_s, "plan / no plan"))
            elif exact is not None and not c_s - 1e-6 <= g_s <= c_s + d + 1e-6:
                self.bad.append((rid, d, c_s, g_s, "outside the bound"))
            elif c_s <= end_s < g_s:
                self.bad.append((rid, d, c_s, g_s, "late where the optimum is on time"))
            elif _risky(got) > 0 and _risky(exact) == 0:
                self.bad.append((rid, d, c_s, g_s, "below the reserve"))
            self.later += g_s > c_s + 1e-6
        self.calls += 1
        return self.exact.next_leg(state, predictions)


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_bounded_plans_keep_the_bound_the_outcome_class_and_the_reserve(name: str) -> None:
    """In every state of 60 seeded requests per recorded network."""
    _skip_without_data(name)
    net = network(name)
    both = _ExactCheckingBounded(net)
    run_requests(both, net, 60)
    assert both.calls > 100
    assert both.bad == [], f"{len(both.bad)} of {both.calls} states: {both.bad[:5]}"


def test_a_huge_bound_stops_at_the_first_incumbent_but_keeps_the_rules() -> None:
    """With a bound of a day the search stops at its first reserve-keeping incumbent (unless it
    is late while an open key is on time): on the embedded network, seeded requests with
    with and without a predicted degradation, some plans are later than the optimum (the rule
    acts), none is late where the optimum is on time (with the window narrowed to end at the
    optimum they all find it), none flies below the reserve where the optimum keeps it."""
    net = default_network()
    exact = OptimalComposer(net, PAPER_PROFILE)
    loose = OptimalComposer(net, PAPER_PROFILE, loss_bound_s=86_400.0)
    reqs = generate_requests(net, PAPER_PROFILE, RequestParams(n_requests=30, seed=3))
    later = narrowed_later = 0
    for req, onset_s, narrow in itertools.product(reqs, (None, 900.0), (False, True)):
        degr: list[Degradation | None] = [None] * len(req.packages_kg)
        if onset_s is not None:  # the first drone degrades (x 1.8) from 900 s on
            degr[0] = Degradation(onset_s, 1.8)
        state = MissionState.start(req)
        e = exact.plan(state, degr)
        c_s = exact.last_arrival_s
        if e is None:
            continue
        if narrow:  # the window ends at the optimum: the bounded plan must still be on time
            win = DeliveryWindow(req.window.start_s, max(req.window.start_s, c_s))
            state = MissionState.start(replace(req, window=win))
        g = loose.plan(state, degr)
        g_s, end_s = loose.last_arrival_s, state.request.window.end_s
        assert g is not None and c_s - 1e-6 <= g_s
        assert not (c_s <= end_s < g_s - 1e-6), (req.request_id, narrow, c_s, g_s)
        assert _risky(g) == 0 or _risky(e) > 0
        later += g_s > c_s + 1e-6
        narrowed_later += narrow and g_s > c_s + 1e-6
    assert later >= 2 and narrowed_later == 0  # (2 requests stop early with the wide window)


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan])
def test_a_negative_or_non_finite_bound_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="loss_bound_s"):
        OptimalComposer(line_network(), PAPER_PROFILE, loss_bound_s=bad)
