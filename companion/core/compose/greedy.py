"""The greedy baseline: always fly at the minimum-energy speed (the paper's "safe yet slow").

The next node is chosen by the same rule as the heuristic (travel + node time + lower bound to
the destination, one hop at a time); only the speed policy differs.

The minimum-energy speed is the speed of the composer's set with the least energy per metre at
the profile's reference payload (:func:`~companion.core.compose.base.min_energy_speed_in`), the
paper's definition (its greedy flies "the minimum energy speed", 70 km/h for its airframe). It
used to be read from the profile's ``min_speed_m_s``, which is that speed only for the ``paper``
profile (calibrated so); for ``phantom3`` it is the airframe's slowest speed, 3 m/s, and the
greedy flew 10.8 km/h, outside its own speed set (issue 17; docs/composition.md).
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.core.compose.base import SPEEDS_KMH, Decision, Degradation, MissionState, phases_for
from companion.core.compose.heuristic import HeuristicComposer, SpeedChoice
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.skyway import SkywayNetwork


class GreedyComposer(HeuristicComposer):
    """One hop at a time at the profile's minimum-energy speed."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        super().__init__(net, profile, 0, speeds_kmh, reserve_pct, name="greedy", flight=flight)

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
