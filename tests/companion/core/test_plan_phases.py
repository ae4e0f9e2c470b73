"""Composers plan every leg's take-off, climb, acceleration, braking and descent at the
envelope's rates (issue 17): through make_composer, composer_within and the offline simulator."""

from __future__ import annotations

import pytest

from companion.core.compose import (
    APPROACHES,
    MissionState,
    NoFailurePredictor,
    expected_route,
    make_composer,
)
from companion.core.compose.base import leg_travel_s
from companion.core.energy import PAPER_PROFILE
from companion.core.envelope import Envelope, phases_within
from companion.core.flight_phases import DEFAULT_PHASES, overhead_s
from companion.core.model import DeliveryWindow, Request
from companion.core.plan_within import composer_within
from companion.core.sim import run_mission
from companion.core.skyway import default_network

NET = default_network()
REQ = Request(1, 0, 85, (0.3, 0.4), DeliveryWindow(300.0, 3000.0))
SITL = Envelope(5.0, climb_m_s=2.5, descent_m_s=1.5, accel_m_s2=1.0, source="SITL-like")
"""The real ArduCopter SITL's defaults (WPNAV_SPEED 500, _UP 250, _DN 150, WPNAV_ACCEL 100)."""


@pytest.mark.parametrize("name", APPROACHES)
def test_every_approach_plans_the_envelopes_phases(name: str) -> None:
    comp = composer_within(name, NET, PAPER_PROFILE, SITL)
    fp = phases_within(DEFAULT_PHASES, SITL)
    assert comp.fm.flight == fp  # type: ignore[attr-defined]
    legs = expected_route(comp, NoFailurePredictor(), MissionState.start(REQ))
    assert legs and legs[-1].to_node == 85
    for leg in legs:
        assert leg.flight == fp
        assert leg.travel_s == pytest.approx(leg.cruise_s + overhead_s(5.0, 5.0, fp))


def test_slower_phases_make_longer_legs_than_the_defaults() -> None:
    fast = composer_within("heuristic", NET, PAPER_PROFILE, Envelope(5.0))
    slow = composer_within("heuristic", NET, PAPER_PROFILE, SITL)
    s = MissionState.start(REQ)
    a, b = fast.next_leg(s, (None, None)), slow.next_leg(s, (None, None))
    assert a.path == b.path and a.phases == b.phases and a.speeds_kmh == (18.0,)
    # climb 2.5 not 3 m/s, descent 1.5 not 2, accel 1 not 4 m/s²: about 10 s more per leg
    assert b.travel_s - a.travel_s == pytest.approx(10.24, abs=0.01)
    assert min(b.expected_battery_pct) < min(a.expected_battery_pct)


def test_no_envelope_or_a_speed_only_envelope_keeps_todays_plans() -> None:
    s = MissionState.start(REQ)
    for name in ("greedy", "heuristic", "lookahead1", "optimal"):
        base = make_composer(name, NET, PAPER_PROFILE)
        assert composer_within(name, NET, PAPER_PROFILE).next_leg(s, (None, None)) == (
            base.next_leg(s, (None, None))
        )
        top = Envelope(max_speed_m_s=57.6 / 3.6)
        capped = composer_within(name, NET, PAPER_PROFILE, top)
        assert capped.fm.flight is DEFAULT_PHASES  # type: ignore[attr-defined]


def test_the_offline_simulator_flies_the_phases_planned() -> None:
    fp = phases_within(DEFAULT_PHASES, SITL)
    comp = composer_within("heuristic", NET, PAPER_PROFILE, Envelope(20.0, 2.5, 1.5, 1.0))
    res = run_mission(comp, NET, PAPER_PROFILE, REQ, NoFailurePredictor(), (None, None),
                      flight=fp)  # fmt: skip
    assert res.success and res.legs
    t = sum(leg_travel_s(leg.phases, fp) for leg in res.legs)
    assert all(leg.flight == fp for leg in res.legs)
    assert res.delivery_s is not None and res.delivery_s >= t
