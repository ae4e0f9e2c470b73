"""The delivery report's plan-watch part (issue 17): did every vehicle hold its plan?

Each companion's report carries ``plan_watch`` (:meth:`companion.app.plan_hold.PlanHold.report`
and the leader's ``speed_cap_m_s``); :func:`plan_watch_summary` gathers it per drone for
``report.json`` and :func:`plan_watch_lines` says it in words.

Examples
--------
>>> s = plan_watch_summary({1: {"plan_watch": {"events": [], "speed_cap_m_s": None}}})
>>> plan_watch_lines(s)
['plan watch: every vehicle held its plan (ground speed, climb, leg time)']
"""

from __future__ import annotations

from typing import Any


def plan_watch_summary(comps: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """Per drone its plan-not-held judgements, and the leader's speed bound (the lowest)."""
    events = {
        str(d): list((c.get("plan_watch") or {}).get("events", []))
        for d, c in sorted(comps.items())
    }
    caps = [
        float(cap)
        for c in comps.values()
        if (cap := (c.get("plan_watch") or {}).get("speed_cap_m_s")) is not None
    ]
    return {"events": events, "speed_cap_m_s": min(caps) if caps else None}


def plan_watch_lines(summary: dict[str, Any]) -> list[str]:
    """The report's lines: one per judgement, and the bound the rest was planned within."""
    out = []
    for d, evs in summary.get("events", {}).items():
        for e in evs:
            leg = int(e["leg_index"]) + 1
            if e["kind"] == "climb":
                got = e.get("flown_climb_m_s")
                flown = "?" if got is None else f"{got:.1f}"
                what = f"climb {flown} of {e['planned_climb_m_s']:.1f} m/s planned"
            else:
                got = e.get("flown_m_s")
                what = (
                    f"{e['kind']}: {'?' if got is None else f'{got:.1f}'} m/s flown of "
                    f"{e['commanded_m_s']:.1f} commanded"
                )
            out.append(f"plan not held: drone {d}, leg {leg}, {what}")
    cap = summary.get("speed_cap_m_s")
    if cap is not None:
        out.append(f"the leader planned the rest within {cap:.1f} m/s ({cap * 3.6:.0f} km/h) flown")
    if not out:
        out.append("plan watch: every vehicle held its plan (ground speed, climb, leg time)")
    return out
