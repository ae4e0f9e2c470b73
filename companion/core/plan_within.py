"""Composers and legs bounded by a top speed (pure): planning with the speed a vehicle flies.

Issue 17: a plan is only as good as the speed the vehicle can hold. The composers already take
their speed set (``speeds_kmh=``); this module builds them with a set capped at a top speed and
with the profile's minimum-energy, base (the heuristic's "maintain") and maximum speeds capped
too, so that no decision, not even "maintain", asks for more than the cap. :func:`capped_leg`
re-times a leg already flown as if cruised at no more than the cap (the leader's arithmetic of
the flown leg after the vehicle could not hold its plan).

Examples
--------
>>> capped_speeds_kmh((70.0, 80.0, 90.0), 80.0)
(70.0, 80.0)
>>> capped_speeds_kmh((70.0, 80.0), 54.0)
(54.0,)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from companion.core.compose import Composer, Leg, SpeedPhase, make_composer
from companion.core.compose.base import SPEEDS_KMH
from companion.core.compose.exhaustive import ExhaustiveComposer
from companion.core.compose.greedy import GreedyComposer
from companion.core.compose.heuristic import HeuristicComposer
from companion.core.compose.lookahead import LookaheadComposer
from companion.core.compose.optimal import OptimalComposer
from companion.core.energy import DroneProfile
from companion.core.skyway import SkywayNetwork

__all__ = ["capped_leg", "capped_profile", "capped_speeds_kmh", "composer_within"]


def capped_speeds_kmh(speeds_kmh: Sequence[float], max_kmh: float | None) -> tuple[float, ...]:
    """The speeds of ``speeds_kmh`` at or below ``max_kmh``; the cap itself if none is
    (never empty); all of them when ``max_kmh`` is ``None``.

    Examples
    --------
    >>> capped_speeds_kmh((70.0, 120.0), None)
    (70.0, 120.0)
    >>> capped_speeds_kmh((120.0, 70.0), 100.0)
    (70.0,)
    """
    if not speeds_kmh:
        raise ValueError("empty speed set")
    if max_kmh is None:
        return tuple(sorted(float(v) for v in speeds_kmh))
    if not max_kmh > 0.0:
        raise ValueError(f"the top speed must be > 0 km/h, got {max_kmh!r}")
    kept = tuple(sorted(float(v) for v in speeds_kmh if v <= max_kmh + 1e-9))
    return kept or (round(float(max_kmh), 3),)


def capped_profile(profile: DroneProfile, max_speed_m_s: float | None) -> DroneProfile:
    """``profile`` with its minimum-energy (the greedy's), base (the heuristic's "maintain")
    and maximum speeds at most ``max_speed_m_s`` (the energy model is a function of speed and
    stays as it is).

    Examples
    --------
    >>> from companion.core.energy import PAPER_PROFILE
    >>> p = capped_profile(PAPER_PROFILE, 15.0)
    >>> p.base_speed_m_s, p.max_speed_m_s
    (15.0, 15.0)
    """
    if max_speed_m_s is None:
        return profile
    return replace(
        profile,
        min_speed_m_s=min(profile.min_speed_m_s, max_speed_m_s),
        base_speed_m_s=min(profile.base_speed_m_s, max_speed_m_s),
        max_speed_m_s=min(profile.max_speed_m_s, max_speed_m_s),
    )


def composer_within(
    name: str,
    net: SkywayNetwork,
    profile: DroneProfile,
    max_speed_m_s: float | None = None,
    speeds_kmh: Sequence[float] = SPEEDS_KMH,
) -> Composer:
    """The approach ``name`` (as :func:`~companion.core.compose.make_composer`) choosing from
    ``speeds_kmh`` capped at ``max_speed_m_s``, with :func:`capped_profile`; exactly
    ``make_composer(name, net, profile)`` with the defaults. ``ValueError`` for an unknown name.
    """
    top_kmh = None if max_speed_m_s is None else max_speed_m_s * 3.6
    speeds = capped_speeds_kmh(speeds_kmh, top_kmh)
    if max_speed_m_s is None and tuple(speeds) == tuple(sorted(SPEEDS_KMH)):
        return make_composer(name, net, profile)
    prof = capped_profile(profile, max_speed_m_s)
    if name in ("baseline", "heuristic"):
        return HeuristicComposer(net, prof, 0, speeds, name=name)
    if name == "greedy":
        return GreedyComposer(net, prof, speeds)
    if name.startswith("lookahead") and name[9:].isdigit() and int(name[9:]) >= 1:
        return LookaheadComposer(net, prof, int(name[9:]), speeds)
    if name == "exhaustive":
        return ExhaustiveComposer(net, prof, speeds_kmh=speeds)
    if name == "optimal":
        return OptimalComposer(net, prof, speeds)
    return make_composer(name, net, prof)  # raises ValueError naming the known ones


def capped_leg(leg: Leg, max_speed_m_s: float | None) -> Leg:
    """``leg`` with every cruise phase at no more than ``max_speed_m_s``, over the same
    distance (a phase flown slower lasts longer).

    Examples
    --------
    >>> from companion.core.compose import Decision
    >>> leg = Leg(0, 1, (0, 1), (SpeedPhase(10.0, 30.0),), 0.0, Decision.MAINTAIN, "", 300.0,
    ...           (90.0,), 0.0, 0.0, 0.0, 0.0, True)
    >>> capped_leg(leg, 15.0).phases
    (SpeedPhase(duration_s=20.0, speed_m_s=15.0),)
    """
    if max_speed_m_s is None or all(p.speed_m_s <= max_speed_m_s for p in leg.phases):
        return leg
    phases = tuple(
        p
        if p.speed_m_s <= max_speed_m_s
        else SpeedPhase(p.distance_m / max_speed_m_s, max_speed_m_s)
        for p in leg.phases
    )
    return replace(leg, phases=phases)
