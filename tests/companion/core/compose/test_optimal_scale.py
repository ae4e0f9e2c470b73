"""The optimal composer's search on large networks (issue 16).

``tie_rule="legacy"`` flies exactly the legs recorded before the change; the default
``tie_rule="first"`` plans, in every state those recorded runs went through, the same optimum:
the same planned delivery and the same feasibility (only the choice among equally early plans
may differ; docs/composition.md "At scale" counts those requests).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import pytest

from companion.core.compose.base import Leg, MissionState
from companion.core.compose.optimal import OptimalComposer
from companion.core.energy import PAPER_PROFILE
from companion.core.forecast import FailureForecast
from companion.core.skyway import SkywayNetwork
from tests.companion.core.compose.optimal_fixture import (
    FIXTURE,
    NETWORKS,
    digest,
    network,
    quanzhou_path,
    run_requests,
)


def _fixture() -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(FIXTURE.read_text(encoding="utf-8"))
    return doc


class _LegacyCheckingFirst:
    """Flies the legacy composer's legs; in every state also plans with the default rule and
    records where the optimum (planned delivery, feasibility) differs."""

    name = "optimal"

    def __init__(self, net: SkywayNetwork) -> None:
        self.legacy = OptimalComposer(net, PAPER_PROFILE, tie_rule="legacy")
        self.first = OptimalComposer(net, PAPER_PROFILE)
        self.calls = 0
        self.other_legs = 0
        self.differ: list[tuple[int, float, float, bool, bool]] = []

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        leg = self.legacy.next_leg(state, predictions)
        value = self.legacy.last_arrival_s
        other = self.first.next_leg(state, predictions)
        got = self.first.last_arrival_s
        self.calls += 1
        self.other_legs += (other.to_node, other.phases) != (leg.to_node, leg.phases)
        same_value = value == got or abs(value - got) <= 1e-6
        if not same_value or other.feasible != leg.feasible:
            self.differ.append((state.request.request_id, value, got, leg.feasible, other.feasible))
        return leg


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_optimal_flies_the_recorded_legs_and_plans_the_same_optimum(name: str) -> None:
    """Every leg of 200 seeded requests per network equals the one recorded before the change
    (legacy rule), and in each of those states the default rule's optimum is the same."""
    if name.startswith("quanzhou") and not quanzhou_path().is_file():
        pytest.skip("../shared/data not present")
    rec = _fixture()["networks"][name]
    net = network(name)
    assert digest(net) == rec["digest"], "the fixture network was rebuilt differently"
    both = _LegacyCheckingFirst(net)
    got = run_requests(both, net, NETWORKS[name])
    differ = [rid for rid, legs in rec["requests"].items() if got[rid] != legs]
    assert differ == [], f"{len(differ)} requests fly other legs: {differ[:10]}"
    assert both.calls > 400
    assert both.differ == [], f"{len(both.differ)} of {both.calls} states: {both.differ[:5]}"


def test_unknown_tie_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="tie_rule"):
        OptimalComposer(network("manhattan208"), PAPER_PROFILE, tie_rule="random")
