"""Failure-sentient composition: the paper's speed heuristic, lookaheads, baselines, an optimal
composer, all behind one incremental :class:`~companion.core.compose.base.Composer` interface.

See ``docs/composition.md`` for the API, the decision table and the failure model.
"""

from __future__ import annotations

from collections.abc import Sequence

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
from companion.core.compose.optimal import DEFAULT_LOSS_BOUND_S, OptimalComposer
from companion.core.compose.risk import ForecastSpread, RiskComposer, with_risk
from companion.core.energy import DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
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


def make_composer(
    name: str,
    net: SkywayNetwork,
    profile: DroneProfile,
    speeds_kmh: Sequence[float] = SPEEDS_KMH,
    flight: FlightPhases | None = DEFAULT_PHASES,
    loss_bound_s: float = DEFAULT_LOSS_BOUND_S,
) -> Composer:
    """A composer by approach name; ``ValueError`` naming the known ones otherwise.

    ``speeds_kmh`` is the speed set it chooses from and ``flight`` the take-off, climb,
    acceleration, braking and descent it plans every leg with (planning within a vehicle's
    envelope: :func:`companion.core.envelope.speeds_within`,
    :func:`companion.core.envelope.phases_within`; both at once:
    :func:`companion.core.plan_within.composer_within`). ``loss_bound_s`` is the optimal's
    (:class:`OptimalComposer`: its plans may deliver that much later than the optimum; 0, the
    default, exact); the other approaches ignore it."""
    v, f = speeds_kmh, flight
    if name == "baseline":
        return BaselineComposer(net, profile, v, flight=f)
    if name == "greedy":
        return GreedyComposer(net, profile, v, flight=f)
    if name == "heuristic":
        return HeuristicComposer(net, profile, speeds_kmh=v, flight=f)
    if name.startswith("lookahead") and name[9:].isdigit() and int(name[9:]) >= 1:
        return LookaheadComposer(net, profile, k=int(name[9:]), speeds_kmh=v, flight=f)
    if name == "exhaustive":
        return ExhaustiveComposer(net, profile, speeds_kmh=v, flight=f)
    if name == "optimal":
        return OptimalComposer(net, profile, v, flight=f, loss_bound_s=loss_bound_s)
    raise ValueError(f"unknown approach {name!r}; known: {', '.join(APPROACHES)}, lookaheadK")


__all__ = [
    "APPROACHES",
    "DEFAULT_LOSS_BOUND_S",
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
