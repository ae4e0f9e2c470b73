"""The words of speed decisions: one place for the texts a person reads, and their parser.

The composers work on the *mission clock*: seconds since the request's time 0 (the clock the
delivery window is on), written ``T+472 s``. A decision's ``reason`` (in the plan, the log and the
delivery report) reads like::

    slow to 100 km/h: drone 3 is predicted to fail right after take-off (T+262 s, 2 s into the
    leg); its severity DLS 0.42 is medium, and a failure early in a flight always slows the swarm

:func:`parse_reason` turns such a text back into numbers (for ``report.json``) and
:func:`short_decision` gives the at most 50-character form a STATUSTEXT can carry.

Examples
--------
>>> mission_clock(471.6)
'T+472 s'
>>> r = failing_reason("slow to 100 km/h", 3, 262.0, 260.0, 2.0, "DLS", 0.42, "mid", 0, "slow")
>>> parse_reason(r)["drone"], parse_reason(r)["score"], parse_reason(r)["level"]
(3, 0.42, 'mid')
>>> short_decision(1, 2, (118, 85), r)
'D1 leg 2 118-85 slow 100 km/h: D3 DLS 0.42'
"""

from __future__ import annotations

import re
from typing import Any

STATUSTEXT_MAX = 50
"""MAVLink STATUSTEXT ``text`` is 50 characters."""

LEVEL_WORDS = {"low": "low", "mid": "medium", "high": "high"}
"""Severity levels (:class:`companion.core.severity.SeverityLevel` values) as a person says them."""

_INTERVALS = ("first", "second", "last")

_RULES = {
    "slow": "a failure early in a flight always slows the swarm",
    "slow_high": "a high severity always slows the swarm",
    "up": "a failure late in a flight at this severity lets the swarm hurry to the node",
    "grey_up": "a failure mid-flight at a low severity speeds the swarm up if the batteries permit",
    "grey_slow": "a failure mid-flight at a medium severity keeps the speed unless a drone could "
    "not reach the node",
}
"""Why the decision table chose as it did, per region (``rule`` of :func:`failing_reason`)."""


def mission_clock(t_s: float) -> str:
    """A mission-clock time, labelled: ``T+472 s``."""
    return f"T+{t_s:.0f} s"


def kmh(speed_m_s: float) -> str:
    """A speed in km/h, as the reasons write it: ``100 km/h``."""
    return f"{speed_m_s * 3.6:.0f} km/h"


def when_in_leg(onset_s: float, depart_s: float, lead_s: float, interval: int) -> str:
    """Where in the flight a predicted failure begins, for a person."""
    into = onset_s - depart_s
    if into < -0.5:
        return (
            f"be failing since {mission_clock(onset_s)}, before the take-off at "
            f"{mission_clock(depart_s)}"
        )
    if into < 0.5:
        return f"be failing already at take-off ({mission_clock(depart_s)})"
    where = (
        "right after take-off"
        if into <= lead_s
        else f"in the {_INTERVALS[interval]} third of the flight"
    )
    return f"fail {where} ({mission_clock(onset_s)}, {into:.0f} s into the leg)"


def failing_reason(
    action: str,
    drone: int,
    onset_s: float,
    depart_s: float,
    lead_s: float,
    score_name: str,
    score: float,
    level: str,
    interval: int,
    rule: str,
    failing: int = 1,
) -> str:
    """The reason of a decision taken for a failure predicted on the flight.

    Parameters
    ----------
    action : str
        What the swarm does, e.g. ``"slow to 100 km/h"``.
    drone, onset_s : int, float
        The most severely degraded drone and its predicted onset (mission s).
    depart_s, lead_s : float
        The leg's take-off (mission s) and the time from take-off to the cruise.
    score_name, score, level : str, float, str
        ``"DLS"`` (one drone failing) or ``"SLS"`` (several), its value, and its level
        (``low``/``mid``/``high``).
    interval : int
        0/1/2: the third of the flight the failure falls in.
    rule : str
        A key of the decision table's explanations (``slow``, ``slow_high``, ``up``, ...).
    failing : int
        How many drones are predicted to fail on the flight.
    """
    who = f"drone {drone} is predicted to {when_in_leg(onset_s, depart_s, lead_s, interval)}"
    lvl = LEVEL_WORDS.get(level, level)
    if score_name == "SLS":
        sev = f"the swarm's severity SLS {score:.2f} ({failing} drones failing) is {lvl}"
    else:
        sev = f"its severity DLS {score:.2f} is {lvl}"
    why = _RULES.get(rule, "")
    return f"{action}: {who}; {sev}" + (f", and {why}" if why else "")


_ACTION = re.compile(r"^(?P<action>slow to|speed up to|maintain) (?P<kmh>\d+) km/h")
_FROM = re.compile(r"^[^:]*? from T\+(?P<switch>\d+) s")
_DRONE = re.compile(r"drone (?P<drone>\d+) is predicted to ")
_AT_TAKEOFF = re.compile(r"be failing already at take-off \(T\+(?P<t>\d+) s\)")
_SINCE = re.compile(
    r"be failing since T\+(?P<onset>\d+) s, before the take-off at T\+(?P<takeoff>\d+) s"
)
_ONSET = re.compile(r"\(T\+(?P<onset>\d+) s, (?P<into>\d+) s into the leg\)")
_SCORE = re.compile(r"(?P<name>DLS|SLS) (?P<score>\d+\.\d+)(?: \((?P<n>\d+) drones failing\))? is "
                    r"(?P<level>low|medium|high)")  # fmt: skip
_WAIT = re.compile(r"wait (?P<wait>\d+) s")


def parse_reason(reason: str) -> dict[str, Any]:
    """The numbers in a decision's reason (``None`` where the text does not say): ``action``
    (``slow``/``speed_up``/``maintain``), ``speed_kmh``, ``switch_mission_s`` (when the new speed
    starts, if not at take-off), ``drone``, ``onset_mission_s``, ``into_leg_s``,
    ``takeoff_mission_s``, ``score_name``, ``score``, ``level`` (``low``/``mid``/``high``),
    ``wait_s``."""
    out: dict[str, Any] = dict.fromkeys(
        ("action", "speed_kmh", "switch_mission_s", "drone", "onset_mission_s", "into_leg_s",
         "takeoff_mission_s", "score_name", "score", "level", "wait_s")
    )  # fmt: skip
    m = _ACTION.match(reason)
    if m:
        out["action"] = {"slow to": "slow", "speed up to": "speed_up"}.get(m["action"], "maintain")
        out["speed_kmh"] = int(m["kmh"])
    m = _FROM.match(reason)
    if m:
        out["switch_mission_s"] = float(m["switch"])
    m = _DRONE.search(reason)
    if m:
        out["drone"] = int(m["drone"])
        rest = reason[m.end() :]
        at = _AT_TAKEOFF.match(rest)
        since = _SINCE.match(rest)
        o = _ONSET.search(rest)
        if at:
            out["onset_mission_s"] = out["takeoff_mission_s"] = float(at["t"])
            out["into_leg_s"] = 0.0
        elif since:
            out["onset_mission_s"] = float(since["onset"])
            out["takeoff_mission_s"] = float(since["takeoff"])
            out["into_leg_s"] = out["onset_mission_s"] - out["takeoff_mission_s"]
        elif o:
            out["onset_mission_s"] = float(o["onset"])
            out["into_leg_s"] = float(o["into"])
            out["takeoff_mission_s"] = out["onset_mission_s"] - out["into_leg_s"]
    m = _SCORE.search(reason)
    if m:
        out["score_name"] = m["name"]
        out["score"] = float(m["score"])
        out["level"] = {"medium": "mid"}.get(m["level"], m["level"])
    m = _WAIT.search(reason)
    if m:
        out["wait_s"] = float(m["wait"])
    return out


def short_decision(leader: int, leg_no: int, path: tuple[int, ...], reason: str) -> str:
    """A decision in at most :data:`STATUSTEXT_MAX` characters (a STATUSTEXT):
    ``D1 leg 2 118-85 slow 100 km/h: D3 DLS 0.42``; the cause is dropped, then the route
    shortened to its ends, when it does not fit."""
    p = parse_reason(reason)
    verb = {"slow": "slow", "speed_up": "fast", "maintain": "keep"}.get(p["action"] or "", "fly")
    speed = f" {p['speed_kmh']} km/h" if p["speed_kmh"] is not None else ""
    cause = ""
    if p["drone"] is not None and p["score_name"] is not None:
        cause = f": D{p['drone']} {p['score_name']} {p['score']:.2f}"
    elif p["action"] == "maintain" and "no failure" in reason:
        cause = ": no failure"
    for route in ("-".join(map(str, path)), f"{path[0]}..{path[-1]}"):
        for tail in (cause, ""):
            text = f"D{leader} leg {leg_no} {route} {verb}{speed}{tail}"
            if len(text) <= STATUSTEXT_MAX:
                return text
    return text[:STATUSTEXT_MAX]
