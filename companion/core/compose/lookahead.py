"""Lookahead optimisation (the paper's section IV.C.1).

With lookahead ``k`` the composer considers every node up to ``k + 1`` hops away (simple paths
that avoid visited nodes) and may fly there without landing in between when the batteries permit
it; the speed heuristic is applied to the whole nonstop flight (its three intervals span the
flight). Lookahead 0 is the plain heuristic.

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> LookaheadComposer(default_network(), PAPER_PROFILE, k=2).name
'lookahead2'
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.core.compose.base import SPEEDS_KMH
from companion.core.compose.heuristic import HeuristicComposer
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.skyway import SkywayNetwork


class LookaheadComposer(HeuristicComposer):
    """The heuristic with lookahead ``k >= 1``."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        k: int = 1,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        if k < 1:
            raise ValueError(f"lookahead k must be >= 1, got {k}")
        super().__init__(
            net, profile, lookahead=k, speeds_kmh=speeds_kmh, reserve_pct=reserve_pct, flight=flight
        )
