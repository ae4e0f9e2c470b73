"""The pure plan-conformance watch: fires when the vehicle cannot hold the plan, never on a
vehicle that flies it (acceleration, climb, turns, noise, braking)."""

from __future__ import annotations

import math
import random

import pytest

from companion.app.plan_watch import LegPlan, PlanNotHeld, PlanWatch, Sample, WatchSettings
from companion.core.compose import SpeedPhase
from companion.core.compose.base import leg_travel_s
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases

FP = DEFAULT_PHASES


def fly(
    distance_m: float,
    cmd_m_s: float,
    *,
    vmax_m_s: float = 99.0,
    climb_m_s: float = FP.climb_rate_m_s,
    noise: float = 0.0,
    dip_at_m: float | None = None,
    second_cmd: tuple[float, float] | None = None,
    dt_s: float = 1.0,
    seed: int = 0,
) -> list[Sample]:
    """A kinematic leg: climb at ``climb_m_s``, accelerate at the planned rate to
    ``min(cmd, vmax)``, cruise (ground speed noise ``noise`` relative; a 3-s dip to 70 % at
    ``dip_at_m``; ``second_cmd`` = (after s of cruise, speed)), brake for the end."""
    rng = random.Random(seed)
    out: list[Sample] = []
    t, alt = 0.0, 0.0
    while alt < FP.cruise_alt_m - 1.5:
        alt = min(FP.cruise_alt_m, alt + climb_m_s * dt_s)
        t += dt_s
        out.append(Sample(t, False, None, 0.0, climb_m_s, alt, distance_m, climbing=True))
    flown, v, t_cruise, dip_left = 0.0, 0.0, 0.0, 0.0
    while flown < distance_m:
        cmd = cmd_m_s
        if second_cmd is not None and t_cruise >= second_cmd[0]:
            cmd = second_cmd[1]
        target = min(cmd, vmax_m_s)
        left = distance_m - flown
        brake_v = math.sqrt(2 * FP.brake_fraction * FP.accel_m_s2 * left)
        target = min(target, brake_v)
        step = FP.accel_m_s2 * dt_s
        v = min(target, v + step) if v < target else max(target, v - step)
        if dip_at_m is not None and flown >= dip_at_m and dip_left == 0.0:
            dip_left, dip_at_m = 3.0, None
        gs = v * (0.7 if dip_left > 0 else 1.0) * (1.0 + noise * rng.uniform(-1, 1))
        dip_left = max(0.0, dip_left - dt_s)
        flown += max(0.1, gs) * dt_s
        t += dt_s
        t_cruise += dt_s
        out.append(Sample(t, True, cmd, gs, 0.0, FP.cruise_alt_m, max(0.0, distance_m - flown)))
    return out


def watch_over(samples: list[Sample], planned_s: float, **kw: float) -> list[PlanNotHeld]:
    w = PlanWatch(WatchSettings(**kw))
    w.start_leg(LegPlan(0, planned_s, FP), 0.0)
    return [e for s in samples if (e := w.observe(s)) is not None]


def planned(distance_m: float, cmd_m_s: float) -> float:
    return leg_travel_s((SpeedPhase(distance_m / cmd_m_s, cmd_m_s),), FP)


def test_a_vehicle_that_flies_the_plan_never_fires() -> None:
    for seed in range(5):  # noise ±5 %, a turn at an inner node, braking at the end
        s = fly(3000.0, 29.17, noise=0.05, dip_at_m=1500.0, seed=seed)
        assert watch_over(s, planned(3000.0, 29.17)) == []


def test_a_speed_change_mid_cruise_is_not_a_failure_to_hold_it() -> None:
    s = fly(4000.0, 27.8, second_cmd=(40.0, 33.3))
    phases = (SpeedPhase(40.0, 27.8), SpeedPhase((4000.0 - 40 * 27.8) / 33.3, 33.3))
    assert watch_over(s, leg_travel_s(phases, FP)) == []


def test_a_vehicle_capped_below_the_commanded_speed_fires_once_with_the_speed_flown() -> None:
    s = fly(3000.0, 29.17, vmax_m_s=15.0, noise=0.03)
    evs = watch_over(s, planned(3000.0, 29.17))
    assert [e.kind for e in evs] == ["speed"]
    e = evs[0]
    assert e.commanded_m_s == 29.17
    assert e.flown_m_s is not None and abs(e.flown_m_s - 15.0) < 0.5
    assert e.projected_leg_s is not None and e.projected_leg_s > 1.5 * e.planned_leg_s
    # the speed is judged after the acceleration (29.17/4 + 3 s) and 10 s of being slow
    t_cruise = next(x.vehicle_s for x in s if x.cruising)
    assert t_cruise + 20.0 <= e.at_vehicle_s <= t_cruise + 25.0
    assert "commanded 29.2 m/s, achieved 15." in e.line()
    assert len(e.short(3)) <= 50 and e.short(3).startswith("D3 plan not held")


def test_nine_percent_slower_is_within_the_tolerance() -> None:
    s = fly(3000.0, 20.0, vmax_m_s=18.4)
    assert watch_over(s, planned(3000.0, 20.0)) == []


def test_a_slow_climb_fires_with_the_climb_flown_then_a_late_leg() -> None:
    s = fly(1500.0, 20.0, climb_m_s=1.0)  # 28.5 s of climb planned ~11.5 s
    evs = watch_over(s, planned(1500.0, 20.0))
    assert [e.kind for e in evs] == ["climb", "leg time"]
    assert evs[0].flown_climb_m_s == pytest.approx(1.0)
    assert evs[0].planned_climb_m_s == FP.climb_rate_m_s
    assert "planned climb 3.0 m/s, achieved 1.0 m/s" in evs[0].line()
    # the late leg held its speed: it does not bound the speed flown
    w = PlanWatch()
    w.start_leg(LegPlan(0, planned(1500.0, 20.0), FP), 0.0)
    for x in s:
        w.observe(x)
    assert w.flown_m_s is None and w.flown_climb_m_s == pytest.approx(1.0)


def test_the_climb_of_the_issue_s_sitl_fires() -> None:
    """ArduCopter SITL: 28 m in 14.7 s (WPNAV_SPEED_UP 250 cm/s) against the plan's 3 m/s."""
    fp = FlightPhases(cruise_alt_m=28.0)
    w = PlanWatch()
    w.start_leg(LegPlan(0, 300.0, fp), 0.0)
    rate = 28.0 / 14.7
    evs = [
        w.observe(Sample(t * 0.5, False, None, 0.0, rate, min(28.0, rate * t * 0.5), 1e4, True))
        for t in range(1, 31)
    ]
    assert [e.kind for e in evs if e is not None] == ["climb"]


def test_bad_samples_are_dropped_and_counted() -> None:
    w = PlanWatch()
    w.start_leg(LegPlan(0, 100.0, FP), 0.0)
    assert w.observe(Sample(1.0, True, 20.0, math.nan, 0.0, 30.0, 100.0)) is None
    assert w.observe(Sample(2.0, True, 20.0, -1.0, 0.0, 30.0, 100.0)) is None
    assert w.observe(Sample(math.inf, True, 20.0, 1.0, 0.0, 30.0, 100.0)) is None
    assert w.samples_dropped == 3


def test_no_leg_no_judgement_and_each_leg_judged_afresh() -> None:
    w = PlanWatch()
    assert w.observe(Sample(1.0, True, 20.0, 1.0, 0.0, 30.0, 1e4)) is None
    for leg in (0, 1):
        w.start_leg(LegPlan(leg, planned(3000.0, 29.17), FP), 0.0)
        for x in fly(3000.0, 29.17, vmax_m_s=15.0):
            w.observe(x)
    assert [(e.leg_index, e.kind) for e in w.events] == [(0, "speed"), (1, "speed")]
    assert w.flown_m_s is not None and abs(w.flown_m_s - 15.0) < 0.1


@pytest.mark.parametrize(
    "kw", [{"speed_ratio": 1.0}, {"speed_ratio": 0.0}, {"hold_s": 0.0}, {"climb_ratio": 0.9}]
)
def test_meaningless_tolerances_are_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        WatchSettings(**kw)


def test_a_stalled_or_erratic_vehicle_is_reported_but_never_bounds_the_plan() -> None:
    """A starved companion on a loaded machine: commands late, the vehicle hovers, then
    lurches; the run is slow but no speed is held."""
    w = PlanWatch()
    w.start_leg(LegPlan(0, planned(3000.0, 27.8), FP), 0.0)
    rng = random.Random(1)
    evs = []
    for t in range(1, 80):
        gs = 0.0 if t < 40 else rng.uniform(0.0, 20.0)
        e = w.observe(Sample(float(t), True, 27.8, gs, 0.0, 30.0, 3000.0 - 5 * t))
        if e is not None:
            evs.append(e)
    assert [(e.kind, e.steady) for e in evs] == [("speed", False)]
    assert w.flown_m_s is None


def test_a_late_take_off_is_not_a_slow_climb() -> None:
    w = PlanWatch()
    w.start_leg(LegPlan(0, 200.0, FP), 0.0)
    on_pad = [Sample(float(t), False, None, 0.0, 0.0, 0.0, 3000.0, True) for t in range(30)]
    climb = [Sample(30.0 + t, False, None, 0.0, 3.0, 3.0 * t, 3000.0, True) for t in range(1, 11)]
    assert [w.observe(x) for x in on_pad + climb] == [None] * 40
