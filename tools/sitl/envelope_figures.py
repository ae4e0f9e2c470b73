"""Planned against flown, per drone of a real-SITL run: speed, leg time, energy (pure).

From the companion's report (``companion<ID>.json``: the plan, the envelope it read, the leg as
it landed) and the harness's :class:`~tools.sitl.summary.DroneResult` (the watcher's truth):

* ``planned_speed_m_s``: the fastest cruise phase of leg 0; ``flown_max_speed_m_s``: the
  highest ground speed the watcher saw;
* ``planned_leg_s`` / ``flown_leg_s`` and their ratio (issue 17: within 10 %);
* ``planned_battery_used_pct``: 100 − the battery the composer expected at the destination when
  it composed leg 0 (``model_predictions_used[0].expected_battery_pct``; older reports: the
  plan's final state) — its energy model with the envelope's battery and the power correction
  it planned with; ``flown_battery_used_pct``: 100 − the battery the vehicle reported when the
  companion saw it land (SITL's own battery model);
* ``plan_power_factor``: the power correction the leader composed leg 0 with (1: none,
  :mod:`companion.app.energy_learning`); ``learned_power_factor``: this drone's estimate at the
  end of the flight (``None``: too little data);
* ``envelope``: the envelope this drone read (its ``source`` names the parameters).

Examples
--------
>>> rep = {"plan": {"legs": [{"phases": [[300.0, 5.0]], "expected_arrival_s": 340.0,
...        "wait_before_s": 0.0}], "state_battery_pct": [62.5], "done": True},
...        "legs": [{"battery_pct": 70.0}], "envelope": {"source": "ArduPilot params x"}}
>>> f = envelope_figures(1, rep, planned_leg_s=340.0, flown_leg_s=350.0, flown_max_m_s=4.96)
>>> f.planned_speed_m_s, f.flown_over_planned, f.planned_battery_used_pct, f.flown_battery_used_pct
(5.0, 1.029, 37.5, 30.0)
>>> rep["model_predictions_used"] = [{"expected_battery_pct": [70.5]}]
>>> rep["energy_fit"] = {"model": "scale", "hover_scale": 0.43}
>>> f = envelope_figures(1, rep, planned_leg_s=340.0, flown_leg_s=350.0, flown_max_m_s=4.96)
>>> f.planned_battery_used_pct, f.plan_power_factor, f.learned_power_factor
(29.5, 1.0, 0.43)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class EnvelopeFigures:
    """One drone's planned and flown figures (``None`` where unknown)."""

    drone_id: int
    planned_speed_m_s: float | None
    flown_max_speed_m_s: float | None
    planned_leg_s: float | None
    flown_leg_s: float | None
    flown_over_planned: float | None
    planned_battery_used_pct: float | None
    flown_battery_used_pct: float | None
    envelope: str
    plan_power_factor: float | None = None
    learned_power_factor: float | None = None


def _get(d: Any, *keys: Any) -> Any:
    for k in keys:
        try:
            d = d[k]
        except (KeyError, IndexError, TypeError):
            return None
    return d


def envelope_figures(
    drone_id: int,
    report: dict[str, Any] | None,
    *,
    planned_leg_s: float | None,
    flown_leg_s: float | None,
    flown_max_m_s: float | None,
) -> EnvelopeFigures:
    """The figures of one drone (drone ids 1..n: the plan's battery list is in that order)."""
    phases = _get(report, "plan", "legs", 0, "phases") or []
    speeds = [float(p[1]) for p in phases if isinstance(p, list | tuple) and len(p) == 2]
    planned_v = max(speeds) if speeds else None
    done = bool(_get(report, "plan", "done"))
    left = _get(report, "plan", "state_battery_pct", drone_id - 1) if done else None
    composed = _get(report, "model_predictions_used", 0, "expected_battery_pct", drone_id - 1)
    if composed is not None:
        left = composed
    plan_k = None if report is None else 1.0
    used = _get(report, "model_predictions_used", 0, "energy_fit")  # when leg 0 was composed
    if used is None:
        used = _get(report, "energy_fit_planned")
    if _get(used, "model") not in (None, "none"):
        plan_k = float(_get(used, "hover_scale"))
    learned = None
    if _get(report, "energy_fit", "model") not in (None, "none"):
        learned = float(_get(report, "energy_fit", "hover_scale"))
    landed = _get(report, "legs", 0, "battery_pct")
    ratio = None
    if planned_leg_s and flown_leg_s is not None:
        ratio = round(flown_leg_s / planned_leg_s, 3)
    env = _get(report, "envelope", "source")
    return EnvelopeFigures(
        drone_id,
        planned_v,
        flown_max_m_s,
        planned_leg_s,
        flown_leg_s,
        ratio,
        None if left is None else round(100.0 - float(left), 1),
        None if landed is None else round(100.0 - float(landed), 1),
        str(env) if env else "-",
        plan_k,
        None if learned is None else round(learned, 3),
    )


def _f(v: float | None, fmt: str = ".1f") -> str:
    return "-" if v is None else format(v, fmt)


def format_envelope_table(figs: Sequence[EnvelopeFigures]) -> str:
    """Planned vs flown, one row per drone, then each drone's envelope source.

    >>> f = EnvelopeFigures(1, 5.0, 4.96, 340.0, 350.0, 1.029, 37.5, 30.0, "ArduPilot params",
    ...                     1.0, 0.43)
    >>> print(format_envelope_table([f]))
    drone  plan m/s  flown max m/s  planned s  flown s  flown/planned  plan batt %  flown batt %
        1       5.0            5.0      340.0    350.0          1.029         37.5          30.0
    drone 1 envelope: ArduPilot params
    drone 1 energy: planned with power x1.00, learned x0.430
    """
    rows = [
        "drone  plan m/s  flown max m/s  planned s  flown s  flown/planned  plan batt %  "
        "flown batt %"
    ]
    for f in figs:
        rows.append(
            f"{f.drone_id:>5}  {_f(f.planned_speed_m_s):>8}  {_f(f.flown_max_speed_m_s):>13}  "
            f"{_f(f.planned_leg_s):>9}  {_f(f.flown_leg_s):>7}  "
            f"{_f(f.flown_over_planned, '.3f'):>13}  {_f(f.planned_battery_used_pct):>11}  "
            f"{_f(f.flown_battery_used_pct):>12}"
        )
    rows += [f"drone {f.drone_id} envelope: {f.envelope}" for f in figs]
    rows += [
        f"drone {f.drone_id} energy: planned with power x{_f(f.plan_power_factor, '.2f')}, "
        f"learned x{_f(f.learned_power_factor, '.3f')}"
        for f in figs
        if f.plan_power_factor is not None or f.learned_power_factor is not None
    ]
    return "\n".join(rows)
