"""The greedy flies the minimum-energy speed of its set (the paper's definition), any profile."""

from __future__ import annotations

import pytest

from companion.core.compose import Decision, GreedyComposer, MissionState
from companion.core.compose.base import SPEEDS_KMH, min_energy_speed_in
from companion.core.energy import (
    PAPER_PROFILE,
    PHANTOM3_PROFILE,
    energy_per_metre_j_m,
    kmh_to_m_s,
)
from companion.core.envelope import Envelope
from companion.core.model import DeliveryWindow, Request
from companion.core.plan_within import composer_within
from companion.core.skyway import default_network

NET = default_network()
REQ = Request(1, 0, 85, (0.5,), DeliveryWindow(300.0, 9000.0))
SET_48 = tuple(v * 0.48 for v in SPEEDS_KMH)  # the phantom3 setting: 33.6..57.6 km/h


def test_paper_greedy_still_flies_70_kmh() -> None:
    leg = GreedyComposer(NET, PAPER_PROFILE).next_leg(MissionState.start(REQ), (None,))
    assert leg.decision is Decision.MIN_ENERGY
    assert [p.speed_m_s for p in leg.phases] == [PAPER_PROFILE.min_speed_m_s]


def test_phantom3_greedy_flies_its_sets_minimum_energy_speed() -> None:
    env = Envelope(max_speed_m_s=16.0)
    comp = composer_within("greedy", NET, PHANTOM3_PROFILE, env, SET_48)
    leg = comp.next_leg(MissionState.start(REQ), (None,))
    v = leg.phases[0].speed_m_s
    assert v * 3.6 == pytest.approx(48.0)  # not the profile's 3 m/s min_speed_m_s
    assert v in comp.fm.speeds_m_s  # type: ignore[attr-defined]
    e = [energy_per_metre_j_m(PHANTOM3_PROFILE, kmh_to_m_s(k), 0.5) for k in SET_48]
    assert energy_per_metre_j_m(PHANTOM3_PROFILE, v, 0.5) == min(e)


def test_a_one_speed_set_is_its_own_minimum() -> None:
    assert min_energy_speed_in(PHANTOM3_PROFILE, [16.0]) == 16.0
    with pytest.raises(ValueError, match="empty"):
        min_energy_speed_in(PHANTOM3_PROFILE, [])
