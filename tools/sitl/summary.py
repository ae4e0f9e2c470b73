"""Per-drone results of a real-SITL run, why a drone failed, the table and the JSON (pure).

Inputs per drone: the watcher's :class:`~tools.sitl.watch.Truth` (what the vehicle did), the
companion's report (``companion<ID>.json``: what it planned), the companion's log lines and
the SITL's own console output (a crash such as ``ERROR: Floating point exception - aborting``
is only visible there). Outputs: a :class:`DroneResult` per drone and :func:`verdict` (every
drone landed within the tolerance of the destination pad).

Figures (vehicle seconds, i.e. simulated time, which runs ``--speedup`` times faster than wall):

* ``powerup_to_departure_s``: ``time_boot_ms`` at departure (the SITL's clock starts at its
  power-up, when the companion connects to SERIAL0);
* ``planned_leg_s``: the companion's plan, leg 0 ``expected_arrival_s - wait_before_s`` (mission
  seconds from take-off to landed at the leg's end, as the composer estimated it);
* ``flown_leg_s``: departure to landed, as the watcher saw it;
* ``landing_error_m``: great-circle distance from the landing position to the pad.

Examples
--------
>>> lines = ["drone 1: MAV_CMD_NAV_TAKEOFF (22) failed: FAILED by the vehicle after 1 attempt"] * 3
>>> command_failures(lines)
['NAV_TAKEOFF FAILED x3']
>>> sitl_crash(["Waiting for connection ....", "ERROR: Floating point exception - aborting"])
'ERROR: Floating point exception - aborting'
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Final

from companion.mavlink.modes import COPTER_MODES
from tools.sitl.layout import EARTH_RADIUS_M
from tools.sitl.watch import Truth

__all__ = [
    "LANDING_TOLERANCE_M",
    "DroneResult",
    "command_failures",
    "distance_m",
    "drone_result",
    "format_table",
    "planned_leg_s",
    "sitl_crash",
    "summary_dict",
    "verdict",
]

LANDING_TOLERANCE_M: Final = 5.0
"""A drone passes when it landed within this distance of the destination pad (the issue)."""
_FAILED = re.compile(r"(?:MAV_CMD_)?([A-Z][A-Z0-9_]+) \(\d+\) failed: (.+?)\s*$")
_NOISE: Final = {"SET_MESSAGE_INTERVAL", "REQUEST_MESSAGE", "REQUEST_AUTOPILOT_CAPABILITIES"}
"""Telemetry requests: their failures do not keep a drone on the ground."""
_CRASH = re.compile(
    r"(ERROR: .*|.*Floating point exception.*|.*Segmentation fault.*|bind failed.*)", re.I
)
_RESULTS: Final = ("TEMPORARILY_REJECTED", "UNSUPPORTED", "DENIED", "FAILED", "IN_PROGRESS")


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Great-circle (haversine) distance in metres.

    >>> round(distance_m(40.746922, -73.97122, 40.760989, -73.973309), 1)
    1574.0
    """
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dp, dl = p2 - p1, math.radians(lon2_deg - lon1_deg)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(math.sqrt(min(1.0, a)))


def _short_cause(cause: str) -> str:
    for word in _RESULTS:
        if cause.upper().startswith(word):
            return word
    if cause.lower().startswith("no command_ack"):
        return "NO ACK"
    return cause[:40]


def command_failures(lines: Iterable[str], top: int = 3) -> list[str]:
    """``"NAV_TAKEOFF FAILED x3"`` for the most frequent failed commands in a companion's log
    (telemetry requests left out: they never keep a drone on the ground).

    >>> command_failures(["x: MAV_CMD_SET_MESSAGE_INTERVAL (511) failed: FAILED by the vehicle"])
    []
    """
    counts: Counter[tuple[str, str]] = Counter()
    for line in lines:
        m = _FAILED.search(line)
        if m:
            counts[(m.group(1), _short_cause(m.group(2)))] += 1
    main = [(k, n) for k, n in counts.most_common() if k[0] not in _NOISE]
    return [f"{cmd} {cause} x{n}" for (cmd, cause), n in main[:top]]


def sitl_crash(lines: Iterable[str]) -> str | None:
    """The SITL's own fatal line (``ERROR: ...``, bind failure), if it printed one."""
    for line in lines:
        m = _CRASH.search(line)
        if m:
            return m.group(1).strip()[:80]
    return None


def planned_leg_s(report: dict[str, Any] | None) -> float | None:
    """Leg 0's planned duration (take-off to landed) from a companion's report, or ``None``."""
    try:
        leg = (report or {})["plan"]["legs"][0]
        return float(leg["expected_arrival_s"]) - float(leg.get("wait_before_s", 0.0))
    except (KeyError, IndexError, TypeError, ValueError):
        return None


@dataclass(frozen=True)
class DroneResult:
    """One drone's outcome (vehicle seconds; ``None`` where it did not happen)."""

    drone_id: int
    instance: int
    departed: bool
    landed: bool
    ok: bool
    powerup_to_departure_s: float | None
    powerup_to_departure_wall_s: float | None
    planned_leg_s: float | None
    flown_leg_s: float | None
    landing_error_m: float | None
    max_rel_alt_m: float
    max_ground_speed_m_s: float
    reason: str
    """One line: ``"landed 0.3 m from node 18's pad"`` or why not."""
    heartbeats: int = 0
    """Autopilot HEARTBEATs the watcher heard (0: it never reached the vehicle)."""
    prearm: tuple[str, ...] = ()
    """The autopilot's distinct PreArm texts, in order."""


def _prearm(truth: Truth) -> tuple[str, ...]:
    seen: list[str] = []
    for _, _, text in truth.texts:
        if text.startswith("PreArm") and text not in seen:
            seen.append(text)
    return tuple(seen)


def drone_result(
    drone_id: int,
    instance: int,
    truth: Truth,
    report: dict[str, Any] | None,
    pad: tuple[float, float],
    pad_name: str,
    speedup: float,
    companion_lines: Sequence[str] = (),
    sitl_lines: Sequence[str] = (),
    tolerance_m: float = LANDING_TOLERANCE_M,
    notes: Sequence[str] = (),
) -> DroneResult:
    """Judge one drone (see the module docstring for the figures).

    ``notes`` are the harness's own observations (a companion that exited early) and go into
    the reason of a failing drone after the SITL's crash line and the failed commands.

    Examples
    --------
    >>> from tools.sitl.watch import Flight
    >>> t = Truth(True, 9, 3, 9, False, 2.5, 200.0, 40.0, -73.0, 0.0, 1,
    ...           (Flight(50.0, 10.0, 190.0, 38.0, 40.0, -73.0),), 30.0, 15.0, 0, (), 0, 0)
    >>> r = drone_result(1, 0, t, None, (40.0, -73.00001), "node 18", 5.0)
    >>> r.ok, r.flown_leg_s, r.powerup_to_departure_wall_s, r.reason
    (True, 140.0, 10.0, "landed 0.9 m from node 18's pad")
    """
    prearm = _prearm(truth)
    dep = truth.departure_boot_s
    flight = truth.last_flight
    landed = flight is not None and flight.landed_boot_s is not None
    err = None
    if landed and flight is not None and flight.landed_lat_deg is not None:
        assert flight.landed_lon_deg is not None
        err = distance_m(flight.landed_lat_deg, flight.landed_lon_deg, pad[0], pad[1])
    flown = None
    if landed and flight is not None and flight.landed_boot_s is not None and dep is not None:
        flown = flight.landed_boot_s - truth.flights[0].departure_boot_s
    ok = err is not None and err <= tolerance_m
    crash = sitl_crash(sitl_lines)
    fails = command_failures(companion_lines)
    if ok:
        assert err is not None
        reason = f"landed {err:.1f} m from {pad_name}'s pad"
    elif err is not None:
        reason = f"landed {err:.1f} m from {pad_name}'s pad (more than {tolerance_m:g} m)"
    else:
        parts = []
        if crash:
            parts.append(f"SITL aborted ({crash})")
        parts += fails
        parts += notes
        if truth.heartbeats == 0:
            parts.append("the watcher never heard the vehicle")
        elif prearm and dep is None:
            parts.append(f"last PreArm: {prearm[-1]!r}")
        if truth.mode is not None and truth.heartbeats:
            mode = COPTER_MODES.get(truth.mode, str(truth.mode))
            parts.append(f"vehicle {'armed' if truth.armed else 'disarmed'} in {mode}")
        what = "never departed" if dep is None else "departed but never landed"
        if dep is not None and truth.rel_alt_m is not None:
            what += f" (last seen {truth.rel_alt_m:.1f} m up)"
        reason = f"drone {drone_id} {what}: " + ("; ".join(parts) or "no reason seen")
    return DroneResult(
        drone_id=drone_id,
        instance=instance,
        departed=dep is not None,
        landed=landed,
        ok=ok,
        powerup_to_departure_s=dep,
        powerup_to_departure_wall_s=None if dep is None else dep / speedup,
        planned_leg_s=planned_leg_s(report),
        flown_leg_s=flown,
        landing_error_m=err,
        max_rel_alt_m=truth.max_rel_alt_m,
        max_ground_speed_m_s=truth.max_ground_speed_m_s,
        reason=reason,
        heartbeats=truth.heartbeats,
        prearm=prearm,
    )


def verdict(results: Sequence[DroneResult]) -> bool:
    """Every drone landed within the tolerance (and there was at least one)."""
    return bool(results) and all(r.ok for r in results)


def _f(v: float | None, fmt: str = ".1f") -> str:
    return "-" if v is None else format(v, fmt)


def format_table(results: Sequence[DroneResult]) -> str:
    """A plain-text table, one row per drone, then each failing drone's reason.

    Times are vehicle (simulated) seconds; ``wall`` is power-up to departure in wall seconds.

    >>> r = DroneResult(1, 0, False, False, False, None, None, 94.0, None, None, 0.0, 0.0, "x")
    >>> print(format_table([r]))
    drone  I  to-departure s   wall s  planned s  flown s  landing m  max m/s  ok
        1  0               -        -       94.0        -          -      0.0  NO
    x
    """
    rows = ["drone  I  to-departure s   wall s  planned s  flown s  landing m  max m/s  ok"]
    for r in results:
        rows.append(
            f"{r.drone_id:>5} {r.instance:>2}  {_f(r.powerup_to_departure_s):>14}  "
            f"{_f(r.powerup_to_departure_wall_s):>7}  {_f(r.planned_leg_s):>9}  "
            f"{_f(r.flown_leg_s):>7}  {_f(r.landing_error_m):>9}  "
            f"{_f(r.max_ground_speed_m_s):>7}  {'yes' if r.ok else 'NO'}"
        )
    rows += [r.reason for r in results if not r.ok]
    return "\n".join(rows)


def summary_dict(results: Sequence[DroneResult], meta: dict[str, Any]) -> dict[str, Any]:
    """The JSON summary: ``meta`` (command, binary, timings), ``ok`` and one entry per drone.

    >>> sorted(summary_dict([], {"n_drones": 0}))
    ['drones', 'n_drones', 'ok']
    """
    if "ok" in meta or "drones" in meta:
        raise ValueError("meta must not carry 'ok' or 'drones'")
    return {**meta, "ok": verdict(results), "drones": [asdict(r) for r in results]}
