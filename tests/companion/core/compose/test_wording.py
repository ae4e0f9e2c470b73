"""Decision wording: person-readable reasons on the mission clock, parsed back into numbers, and
the STATUSTEXT short form within 50 characters."""

from __future__ import annotations

import pytest

from companion.core.compose.wording import (
    STATUSTEXT_MAX,
    failing_reason,
    mission_clock,
    parse_reason,
    short_decision,
)
from tests.companion.core.compose.test_heuristic import _decide


def test_mission_clock_is_labelled() -> None:
    assert mission_clock(471.6) == "T+472 s"


@pytest.mark.parametrize(
    ("onset", "depart", "words", "into"),
    [
        (262.0, 260.0, "right after take-off (T+262 s, 2 s into the leg)", 2.0),
        (300.0, 260.0, "in the first third of the flight (T+300 s, 40 s into the leg)", 40.0),
        (452.0, 452.0, "be failing already at take-off (T+452 s)", 0.0),
        (261.0, 452.0, "be failing since T+261 s, before the take-off at T+452 s", -191.0),
    ],
)
def test_reason_reads_and_parses_back(onset: float, depart: float, words: str, into: float) -> None:
    r = failing_reason("slow to 100 km/h", 3, onset, depart, 10.0, "DLS", 0.42, "mid", 0, "slow")
    assert r.startswith("slow to 100 km/h: drone 3 is predicted to ") and words in r
    assert "its severity DLS 0.42 is medium" in r
    p = parse_reason(r)
    assert p["action"] == "slow" and p["speed_kmh"] == 100 and p["drone"] == 3
    assert p["onset_mission_s"] == onset and p["takeoff_mission_s"] == depart
    assert p["into_leg_s"] == into
    assert (p["score_name"], p["score"], p["level"]) == ("DLS", 0.42, "mid")


def test_swarm_severity_and_switch_time() -> None:
    r = failing_reason(
        "speed up to 120 km/h from T+76 s", 2, 76.0, 0.0, 10.0, "SLS", 0.3, "low", 2, "up", 2
    )
    p = parse_reason(r)
    assert p["action"] == "speed_up" and p["switch_mission_s"] == 76.0
    assert p["score_name"] == "SLS" and "2 drones failing" in r


@pytest.mark.parametrize(("onset", "k"), [(0.02, 1.5), (0.25, 1.2), (0.5, 1.2), (0.5, 2.0),
                                          (0.7, 1.2), (0.7, 4.0)])  # fmt: skip
def test_every_heuristic_reason_parses(onset: float, k: float) -> None:
    decision, reason, speeds, _ = _decide(onset, k)
    p = parse_reason(reason)
    assert p["drone"] == 1 and p["score_name"] == "DLS" and p["level"] in ("low", "mid", "high")
    assert p["speed_kmh"] == round(speeds[-1])
    assert {"slow_down": "slow", "speed_up": "speed_up", "maintain": "maintain"}[
        decision.value
    ] == p["action"]


def test_short_form_fits_a_statustext() -> None:
    r = failing_reason("slow to 100 km/h", 3, 452.0, 452.0, 10.0, "DLS", 0.41, "mid", 0, "slow")
    assert short_decision(1, 2, (118, 85), r) == "D1 leg 2 118-85 slow 100 km/h: D3 DLS 0.41"
    long_path = tuple(range(100, 120))
    s = short_decision(12, 10, long_path, r)
    assert len(s) <= STATUSTEXT_MAX and s.startswith("D12 leg 10 100..119 slow 100 km/h")
    keep = short_decision(1, 1, (0, 18, 118), "maintain 105 km/h: no failure is predicted")
    assert keep == "D1 leg 1 0-18-118 keep 105 km/h: no failure"
