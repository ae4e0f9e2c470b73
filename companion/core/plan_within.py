"""Composers and legs within an :class:`~companion.core.envelope.Envelope` (pure).

Issue 17: a plan is only as good as the speed the vehicle can hold. The composers already take
their speed set (``speeds_kmh=``); :func:`composer_within` builds one with the set capped by the
envelope (:func:`~companion.core.envelope.speeds_within`) and the profile's minimum-energy (the
greedy's), base (the heuristic's "maintain") and maximum speeds capped too
(:func:`~companion.core.envelope.profile_within`), so that no decision, not even "maintain",
asks for more than the vehicle flies. :func:`capped_leg` re-times a leg already flown as if
cruised at no more than a top speed (the leader's arithmetic of the flown leg after the vehicle
could not hold its plan).

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> c = composer_within("heuristic", default_network(), PAPER_PROFILE, Envelope(20.0))
>>> [round(v * 3.6, 1) for v in c.fm.speeds_m_s], round(c.fm.base_m_s, 1)
([70.0, 72.0], 20.0)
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
from companion.core.envelope import Envelope, profile_within, speeds_within
from companion.core.skyway import SkywayNetwork

__all__ = ["capped_leg", "composer_within"]


def composer_within(
    name: str,
    net: SkywayNetwork,
    profile: DroneProfile,
    env: Envelope | None = None,
    speeds_kmh: Sequence[float] = SPEEDS_KMH,
) -> Composer:
    """The approach ``name`` (as :func:`~companion.core.compose.make_composer`) choosing from
    ``speeds_kmh`` within ``env`` (``None``: unbounded), with the profile within it; exactly
    ``make_composer(name, net, profile)`` with the defaults. ``ValueError`` for an unknown name.
    """
    env = env or Envelope()
    speeds = speeds_within(speeds_kmh, env)
    if env.max_speed_m_s is None and speeds == tuple(sorted(SPEEDS_KMH)):
        return make_composer(name, net, profile)
    prof = profile_within(profile, env)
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
