"""The delivery report's plan-watch lines (issue 17)."""

from __future__ import annotations

from typing import Any

from tools.demo_plan import plan_watch_lines, plan_watch_summary


def test_plan_not_held_is_in_the_report_with_the_bound_the_leader_used() -> None:
    ev = {"leg_index": 0, "kind": "speed", "commanded_m_s": 29.2, "flown_m_s": 15.0,
          "planned_climb_m_s": 3.0, "flown_climb_m_s": None}  # fmt: skip
    climb = {**ev, "kind": "climb", "flown_m_s": None, "flown_climb_m_s": 1.9}
    comps: dict[int, dict[str, Any]] = {
        1: {"plan_watch": {"events": [], "speed_cap_m_s": 15.0}},
        2: {"plan_watch": {"events": [ev, climb], "speed_cap_m_s": None}},
        3: {},  # an older companion: no plan watch
    }
    s = plan_watch_summary(comps)
    assert s["speed_cap_m_s"] == 15.0 and s["events"]["3"] == []
    assert plan_watch_lines(s) == [
        "plan not held: drone 2, leg 1, speed: 15.0 m/s flown of 29.2 commanded",
        "plan not held: drone 2, leg 1, climb 1.9 of 3.0 m/s planned",
        "the leader planned the rest within 15.0 m/s (54 km/h) flown",
    ]
    assert plan_watch_lines({}) == [
        "plan watch: every vehicle held its plan (ground speed, climb, leg time)"
    ]
