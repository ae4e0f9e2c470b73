"""The greedy baseline: always fly at the minimum-energy speed (the paper's "safe yet slow").

The next node is chosen by the same rule as the heuristic (travel + node time + lower bound to
the destination, one hop at a time); only the speed policy differs.
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.core.compose.base import SPEEDS_KMH, Decision, Degradation, MissionState, phases_for
from companion.core.compose.heuristic import HeuristicComposer, SpeedChoice
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.skyway import SkywayNetwork


class GreedyComposer(HeuristicComposer):
    """One hop at a time at the profile's minimum-energy speed."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
    ) -> None:
        super().__init__(net, profile, 0, speeds_kmh, reserve_pct, name="greedy")

    def speed(
        self,
        state: MissionState,
        distance_m: float,
        depart_s: float,
        degradations: Sequence[Degradation | None],
    ) -> SpeedChoice:
        """Always the minimum-energy speed."""
        v = self.fm.min_energy_m_s
        return SpeedChoice(
            Decision.MIN_ENERGY,
            f"fly {v * 3.6:.0f} km/h: the greedy composer always flies the minimum-energy speed",
            phases_for(distance_m, v),
        )
