"""The exhaustive baseline: the speed heuristic run on the top-100 shortest simple paths.

When it has no route (at the source), the composer takes the ``top_k`` shortest simple paths by
distance (``networkx.shortest_simple_paths``), flies each one in expectation with the heuristic's
speed decisions, a full recharge at every node and the wait at the second-last node, and keeps
the best: no predicted infeasible leg first, then the earliest expected delivery. The chosen
route travels in :attr:`Leg.planned_route` / :attr:`MissionState.planned_route`; at each later
node the heuristic re-decides the speed of the next segment with the new predictions, on that
route.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import networkx as nx

from companion.core.compose.base import (
    SPEEDS_KMH,
    CompositionError,
    Degradation,
    FlightModel,
    Leg,
    MissionState,
    degradations_from_forecasts,
)
from companion.core.compose.heuristic import heuristic_speed
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.forecast import FailureForecast
from companion.core.skyway import SkywayNetwork


class ExhaustiveComposer:
    """Best of the heuristic on the ``top_k`` shortest simple paths."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        top_k: int = 100,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        if top_k < 1:
            raise ValueError(f"top_k must be >= 1, got {top_k}")
        self.fm = FlightModel(net, profile, speeds_kmh, reserve_pct, flight)
        self.top_k = top_k
        self.name = "exhaustive"

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        """The next segment of the best route, at the heuristic's speed."""
        if state.at_destination:
            raise CompositionError("the swarm is already at its destination")
        degr = degradations_from_forecasts(state, predictions)
        route = state.planned_route
        if not self._valid(state, route):
            route = self.best_route(state, degr)
        return self._leg(state, route, degr)

    def best_route(
        self, state: MissionState, degradations: Sequence[Degradation | None]
    ) -> tuple[int, ...]:
        """Nodes after the current one of the best of the top-k paths (in expectation)."""
        dest = state.request.destination_node
        try:
            paths = itertools.islice(
                nx.shortest_simple_paths(self.fm.net.graph, state.node_id, dest, "length_m"),
                self.top_k,
            )
            best: tuple[tuple[bool, float, int], tuple[int, ...]] | None = None
            for path in paths:
                key = self.evaluate(state, tuple(path[1:]), degradations)
                if best is None or key < best[0]:
                    best = (key, tuple(path[1:]))
        except nx.NetworkXNoPath:
            best = None
        if best is None:
            raise CompositionError(f"node {dest} is unreachable from node {state.node_id}")
        return best[1]

    def evaluate(
        self,
        state: MissionState,
        route: tuple[int, ...],
        degradations: Sequence[Degradation | None],
    ) -> tuple[bool, float, int]:
        """(any leg predicted infeasible, expected delivery time, stops) of flying ``route``."""
        s = state
        infeasible = False
        for i in range(len(route)):
            leg = self._leg(s, route[i:], degradations)
            infeasible |= not leg.feasible
            s = s.after_leg(
                leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct
            )
        return infeasible, s.time_s, len(route)

    def _valid(self, state: MissionState, route: tuple[int, ...]) -> bool:
        if not route or route[-1] != state.request.destination_node:
            return False
        g = self.fm.net.graph
        return all(g.has_edge(a, b) for a, b in itertools.pairwise((state.node_id, *route)))

    def _leg(
        self,
        state: MissionState,
        route: tuple[int, ...],
        degradations: Sequence[Degradation | None],
    ) -> Leg:
        nxt = route[0]
        dist = self.fm.segment_m(state.node_id, nxt)
        choice = heuristic_speed(self.fm, state, dist, state.time_s, degradations)
        leg = self.fm.build_leg(
            state,
            (state.node_id, nxt),
            dist,
            choice.phases,
            degradations,
            choice.decision,
            choice.reason,
            planned_route=route[1:],
        )
        return self.fm.with_wait_if_early(state, leg, degradations)
