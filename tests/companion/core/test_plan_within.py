"""Composers bounded by a top speed: every approach, every leg within it; legs re-timed."""

from __future__ import annotations

import pytest

from companion.core.compose import (
    APPROACHES,
    MissionState,
    NoFailurePredictor,
    expected_route,
    make_composer,
)
from companion.core.energy import PAPER_PROFILE
from companion.core.envelope import Envelope
from companion.core.model import DeliveryWindow, Request
from companion.core.plan_within import capped_leg, composer_within
from companion.core.skyway import default_network

NET = default_network()
REQ = Request(1, 0, 85, (0.3, 0.4), DeliveryWindow(300.0, 3000.0))


@pytest.mark.parametrize("name", APPROACHES)
def test_every_approach_plans_within_the_top_speed(name: str) -> None:
    top = 57.6 / 3.6
    comp = composer_within(name, NET, PAPER_PROFILE, Envelope(max_speed_m_s=top))
    legs = expected_route(comp, NoFailurePredictor(), MissionState.start(REQ))
    assert legs and legs[-1].to_node == 85
    assert all(p.speed_m_s <= top + 1e-9 for leg in legs for p in leg.phases)
    assert comp.name == name


def test_no_cap_is_make_composer() -> None:
    a = composer_within("heuristic", NET, PAPER_PROFILE)
    b = make_composer("heuristic", NET, PAPER_PROFILE)
    s = MissionState.start(REQ)
    assert a.next_leg(s, (None, None)) == b.next_leg(s, (None, None))
    with pytest.raises(ValueError, match="unknown approach"):
        composer_within("bogus", NET, PAPER_PROFILE, Envelope(10.0))


def test_a_capped_leg_lasts_longer_over_the_same_distance() -> None:
    leg = composer_within("heuristic", NET, PAPER_PROFILE).next_leg(
        MissionState.start(REQ), (None, None)
    )
    slow = capped_leg(leg, 15.0)
    assert sum(p.distance_m for p in slow.phases) == pytest.approx(leg.distance_m)
    assert slow.travel_s > leg.travel_s and all(p.speed_m_s == 15.0 for p in slow.phases)
    assert capped_leg(leg, 40.0) is leg and capped_leg(leg, None) is leg
