"""The no-failure baseline: the heuristic at base speed in a world without failures.

The composer is the plain heuristic; what makes it the baseline is how it is run: with
:class:`~companion.core.compose.base.NoFailurePredictor` and, in the simulator, no true failures
(``tools.experiments composition`` does both).
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.core.compose.base import SPEEDS_KMH
from companion.core.compose.heuristic import HeuristicComposer
from companion.core.energy import DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.skyway import SkywayNetwork


class BaselineComposer(HeuristicComposer):
    """The heuristic, named ``baseline``; fly it with no predictions and no true failures."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        super().__init__(net, profile, 0, speeds_kmh, name="baseline", flight=flight)
