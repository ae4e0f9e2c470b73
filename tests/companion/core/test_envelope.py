"""The envelope: merging, the swarm at its slowest member, planning within it."""

from __future__ import annotations

import math

import pytest

from companion.core.compose import SPEEDS_KMH, HeuristicComposer
from companion.core.energy import PAPER_PROFILE, kmh_to_m_s
from companion.core.envelope import (
    Envelope,
    EnvelopeError,
    envelope_from_dict,
    envelope_to_dict,
    merge,
    phases_within,
    profile_within,
    speeds_within,
    swarm_envelope,
)
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.skyway import network_or_default


def test_merge_takes_the_tighter_bound_and_keeps_known_fields() -> None:
    a = Envelope(max_speed_m_s=15.0, climb_m_s=2.5, source="a")
    b = Envelope(max_speed_m_s=12.0, battery_mah=3300.0, source="b")
    m = merge(a, b)
    assert (m.max_speed_m_s, m.climb_m_s, m.battery_mah) == (12.0, 2.5, 3300.0)
    assert m.source == "a; b"
    assert merge(Envelope(), Envelope()) == Envelope()


def test_the_slowest_member_bounds_the_swarm() -> None:
    envs = [Envelope(max_speed_m_s=v, climb_m_s=c) for v, c in ((16.0, 3.0), (5.0, 4.0), (9.0, 2))]
    s = swarm_envelope(envs)
    assert s.max_speed_m_s == 5.0
    assert s.climb_m_s == 2.0


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_meaningless_values_are_refused(bad: float) -> None:
    with pytest.raises(EnvelopeError, match="max_speed_m_s"):
        Envelope(max_speed_m_s=bad)


def test_speed_set_is_capped_never_empty_and_includes_the_cap() -> None:
    assert speeds_within(SPEEDS_KMH, Envelope()) == SPEEDS_KMH
    assert speeds_within(SPEEDS_KMH, Envelope(max_speed_m_s=50.0)) == SPEEDS_KMH
    capped = speeds_within(SPEEDS_KMH, Envelope(max_speed_m_s=kmh_to_m_s(92.0)))
    assert capped == (70.0, 75.0, 80.0, 85.0, 90.0, 92.0)
    assert speeds_within(SPEEDS_KMH, Envelope(max_speed_m_s=5.0)) == (18.0,)
    with pytest.raises(EnvelopeError):
        speeds_within((), Envelope())


def test_profile_within_caps_the_band_and_replaces_the_battery() -> None:
    env = Envelope(max_speed_m_s=15.0, battery_mah=3300.0, battery_v=12.6)
    p = profile_within(PAPER_PROFILE, env)
    assert p.max_speed_m_s == p.base_speed_m_s == p.min_speed_m_s == pytest.approx(15.0)
    assert p.battery_capacity_j == pytest.approx(3.3 * 12.6 * 3600.0)
    assert p.power_efficiency == PAPER_PROFILE.power_efficiency  # the airframe is kept


def test_phases_within_takes_climb_descent_and_acceleration() -> None:
    fp = phases_within(DEFAULT_PHASES, Envelope(climb_m_s=2.5, descent_m_s=0.5, accel_m_s2=1.0))
    assert fp.climb_rate_m_s == 2.5
    assert fp.descent_rate_m_s == DEFAULT_PHASES.land_rate_m_s  # never below the landing rate
    assert fp.accel_m_s2 == 1.0


def test_wire_round_trip_and_bad_bodies() -> None:
    env = Envelope(5.0, 2.5, 1.5, 1.0, 3300.0, 12.6, "ArduPilot params")
    assert envelope_from_dict(envelope_to_dict(env)) == env
    with pytest.raises(ValueError):
        envelope_from_dict([1, 2])
    with pytest.raises(ValueError):
        envelope_from_dict({"max_speed_m_s": "fast"})
    with pytest.raises(ValueError):
        envelope_from_dict({"max_speed_m_s": -3})


def test_a_composer_built_within_the_envelope_plans_only_flyable_speeds() -> None:
    net = network_or_default(None)
    env = Envelope(max_speed_m_s=5.0)
    comp = HeuristicComposer(
        net, profile_within(PAPER_PROFILE, env), 0, speeds_within(SPEEDS_KMH, env)
    )
    assert max(comp.fm.speeds_m_s) == pytest.approx(5.0)
    assert comp.fm.base_m_s == pytest.approx(5.0)
