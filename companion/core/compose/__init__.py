"""Failure-sentient composition: the paper's speed heuristic, lookaheads, baselines, an optimal
composer, all behind one incremental :class:`~companion.core.compose.base.Composer` interface.

See ``docs/composition.md`` for the API, the decision table and the failure model.
"""

from __future__ import annotations

from companion.core.compose.base import (
    SPEEDS_KMH,
    Composer,
    CompositionError,
    Decision,
    Degradation,
    FlightModel,
    Leg,
    MissionState,
    NoFailurePredictor,
    Predictor,
    SpeedPhase,
    expected_route,
)
from companion.core.compose.baseline import BaselineComposer
from companion.core.compose.exhaustive import ExhaustiveComposer
from companion.core.compose.greedy import GreedyComposer
from companion.core.compose.heuristic import HeuristicComposer
from companion.core.compose.lookahead import LookaheadComposer
from companion.core.compose.optimal import OptimalComposer
from companion.core.compose.risk import ForecastSpread, RiskComposer, with_risk
from companion.core.energy import DroneProfile
from companion.core.skyway import SkywayNetwork

APPROACHES: tuple[str, ...] = (
    "baseline",
    "greedy",
    "heuristic",
    "lookahead1",
    "lookahead2",
    "exhaustive",
    "optimal",
)
"""Approach names, in the order of the experiments' tables and figures."""


def make_composer(name: str, net: SkywayNetwork, profile: DroneProfile) -> Composer:
    """A composer by approach name; ``ValueError`` naming the known ones otherwise."""
    if name == "baseline":
        return BaselineComposer(net, profile)
    if name == "greedy":
        return GreedyComposer(net, profile)
    if name == "heuristic":
        return HeuristicComposer(net, profile)
    if name.startswith("lookahead") and name[9:].isdigit() and int(name[9:]) >= 1:
        return LookaheadComposer(net, profile, k=int(name[9:]))
    if name == "exhaustive":
        return ExhaustiveComposer(net, profile)
    if name == "optimal":
        return OptimalComposer(net, profile)
    raise ValueError(f"unknown approach {name!r}; known: {', '.join(APPROACHES)}, lookaheadK")


__all__ = [
    "APPROACHES",
    "SPEEDS_KMH",
    "BaselineComposer",
    "Composer",
    "CompositionError",
    "Decision",
    "Degradation",
    "ExhaustiveComposer",
    "FlightModel",
    "ForecastSpread",
    "GreedyComposer",
    "HeuristicComposer",
    "Leg",
    "LookaheadComposer",
    "MissionState",
    "NoFailurePredictor",
    "OptimalComposer",
    "Predictor",
    "RiskComposer",
    "SpeedPhase",
    "expected_route",
    "make_composer",
    "with_risk",
]
