"""Composers and legs within an :class:`~companion.core.envelope.Envelope` (pure).

Issue 17: a plan is only as good as the speed the vehicle can hold. The composers already take
their speed set (``speeds_kmh=``); :func:`composer_within` builds one with the set capped by the
envelope (:func:`~companion.core.envelope.speeds_within`) and the profile's minimum-energy (the
greedy's), base (the heuristic's "maintain") and maximum speeds capped too
(:func:`~companion.core.envelope.profile_within`), so that no decision, not even "maintain",
asks for more than the vehicle flies; and every leg's take-off, climb, acceleration, braking and
descent are planned at the envelope's climb, descent and acceleration
(:func:`~companion.core.envelope.phases_within`), as the live leader plans them.
:func:`capped_leg` re-times a leg already flown as if cruised at no more than a top speed (the
leader's arithmetic of the flown leg after the vehicle could not hold its plan).

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> c = composer_within("heuristic", default_network(), PAPER_PROFILE, Envelope(20.0))
>>> [round(v * 3.6, 1) for v in c.fm.speeds_m_s], round(c.fm.base_m_s, 1)
([70.0, 72.0], 20.0)
>>> slow = Envelope(5.0, climb_m_s=2.5, descent_m_s=1.5, accel_m_s2=1.0)
>>> c = composer_within("greedy", default_network(), PAPER_PROFILE, slow)
>>> c.fm.flight.climb_rate_m_s, c.fm.flight.accel_m_s2, round(c.fm.leg_time_s(1574.0, 5.0), 1)
(2.5, 1.0, 358.2)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from companion.core.compose import (
    DEFAULT_LOSS_BOUND_S,
    Composer,
    Leg,
    SpeedPhase,
    make_composer,
)
from companion.core.compose.base import SPEEDS_KMH
from companion.core.energy import DroneProfile
from companion.core.envelope import Envelope, phases_within, profile_within, speeds_within
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.skyway import SkywayNetwork

__all__ = ["capped_leg", "composer_within"]


def composer_within(
    name: str,
    net: SkywayNetwork,
    profile: DroneProfile,
    env: Envelope | None = None,
    speeds_kmh: Sequence[float] = SPEEDS_KMH,
    phases: FlightPhases = DEFAULT_PHASES,
    loss_bound_s: float = DEFAULT_LOSS_BOUND_S,
) -> Composer:
    """The approach ``name`` (as :func:`~companion.core.compose.make_composer`) choosing from
    ``speeds_kmh`` within ``env`` (``None``: unbounded), with the profile within it and every
    leg's take-off, climb, acceleration, braking and descent at the envelope's rates
    (:func:`~companion.core.envelope.phases_within` of ``phases``); exactly
    ``make_composer(name, net, profile)`` with the defaults. ``ValueError`` for an unknown name.
    ``loss_bound_s``: the optimal's loss bound (:func:`~companion.core.compose.make_composer`).
    """
    env = env or Envelope()
    speeds = speeds_within(speeds_kmh, env)
    prof = profile_within(profile, env)
    return make_composer(name, net, prof, speeds, phases_within(phases, env), loss_bound_s)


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
