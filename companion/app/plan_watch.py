"""Does the vehicle hold its plan? A pure plan-conformance watch (issue 17, item 3).

An accepted DO_CHANGE_SPEED is not a speed flown: a real ArduCopter accepts 29.2 m/s and flies
at its ``WPNAV_SPEED`` (15 m/s in the issue's SITL run); it climbs at ``WPNAV_SPEED_UP``, not at
the planned rate. :class:`PlanWatch` is fed the current leg's plan (:class:`LegPlan`: the
commanded speeds come with the samples, the planned climb and pad-to-pad time from the leg's
phases and :class:`~companion.core.flight_phases.FlightPhases`) and the vehicle's telemetry
(:class:`Sample`: ground speed and climb from VFR_HUD, the distance still to fly along the leg's
path from GLOBAL_POSITION_INT), with the vehicle time passed in. It reads no clock.

It judges three things, each once per leg (:class:`PlanNotHeld`, ``kind``):

* ``"speed"``: in cruise, once the vehicle had time to reach the commanded speed
  (``commanded / accel + settle_margin_s`` after the command changed or the pilot turned for
  the next node of the path: a turn over an inner node slows the vehicle) and before it must brake
  for the leg's end (the braking distance of the commanded speed plus ``brake_margin_m``), the
  achieved ground speed stays below ``speed_ratio`` (90 %) of the commanded one for
  ``hold_s`` (10 s of vehicle time). Short dips (a turn over an inner node, a gust, noise)
  do not last 10 s; a steady wind of less than 10 % of the speed is tolerated. The speed flown
  is the median ground speed of that run (robust to noise). Only a *steady* run (its middle
  80 % within ``steady_spread``, 20 %, of the median, and the median at least
  ``min_flown_m_s``, 1 m/s: :func:`steady`) is a speed the vehicle holds and bounds the plan
  (:attr:`PlanWatch.flown_m_s`); a stalled or erratic vehicle (a command late, a starved
  companion on a loaded machine) is reported with ``steady=False`` and never planned with.
* ``"climb"``: once off the pad (a late take-off is not a slow climb), the climb from lift-off
  to ``cruise_alt_m - climb_done_m`` (where the pilot starts its cruise) takes more than
  ``climb_ratio`` (1.2) times the planned time to that height (:func:`planned_climb_s`: the
  vertical acceleration, then the climb rate) plus ``climb_margin_s`` (2 s, for the telemetry
  steps: 1.5 s of vehicle time at the demo's 15x). The climb flown is the median climb rate in
  the middle of the climb. The issue's SITL (28 m in 14.7 s, ``WPNAV_SPEED_UP`` 2.5 m/s
  against the planned 3 m/s) is caught.
* ``"leg time"``: in cruise (under the same conditions as the speed check), the projected
  pad-to-pad time (time since take-off, plus the distance left at the median recent ground
  speed, plus the planned braking, settling and descent) exceeds the planned one by more than
  ``leg_time_ratio`` (10 %) plus ``leg_time_margin_s`` (5 s), for ``hold_s``.

Leg times are counted from the lift-off (the ARM and the take-off command before it are not
flight: refused ARMs back off for seconds and are reported elsewhere, and a starved companion's
late command is its own delay, not the vehicle's) against the planned pad-to-pad time less the
planned ``arm_s``.

Examples
--------
>>> from companion.core.flight_phases import DEFAULT_PHASES
>>> w = PlanWatch()
>>> w.start_leg(LegPlan(0, 200.0, DEFAULT_PHASES), 0.0)
>>> out = [w.observe(Sample(float(t), True, 29.0, 15.0, 0.0, 30.0, 3000.0)) for t in range(60)]
>>> ev = next(e for e in out if e is not None)
>>> ev.kind, ev.commanded_m_s, ev.flown_m_s
('speed', 29.0, 15.0)
>>> w.flown_m_s
15.0
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from companion.core.flight_phases import (
    DEFAULT_PHASES,
    FlightPhases,
    brake_distance_m,
    brake_excess_s,
    descent_s,
)

__all__ = [
    "LegPlan",
    "PlanNotHeld",
    "PlanWatch",
    "Sample",
    "WatchSettings",
    "planned_climb_s",
    "steady",
]


def steady(speeds: Sequence[float], spread: float = 0.2, floor_m_s: float = 1.0) -> bool:
    """Whether ``speeds`` are one speed held: the middle 80 % within ``spread`` of their median,
    and the median at least ``floor_m_s``.

    Examples
    --------
    >>> steady([15.0, 15.2, 14.9, 15.1, 14.8])
    True
    >>> steady([0.0, 3.0, 9.0, 14.0, 2.0]), steady([0.2, 0.3, 0.2])
    (False, False)
    """
    xs = sorted(speeds)
    if not xs:
        return False
    cut = int(len(xs) * 0.1)
    mid = xs[cut : len(xs) - cut]
    med = statistics.median(xs)
    return med >= floor_m_s and mid[-1] - mid[0] <= spread * med


def planned_climb_s(height_m: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Planned time from lift-off to ``height_m``: vertical acceleration at ``vert_accel_m_s2``
    to ``climb_rate_m_s``, then that rate (the braking at the top is not reached).

    Examples
    --------
    >>> round(planned_climb_s(26.5), 2)
    9.33
    >>> round(planned_climb_s(0.6), 3)
    0.632
    """
    va, cr = fp.vert_accel_m_s2, fp.climb_rate_m_s
    h_acc = cr * cr / (2.0 * va)
    if height_m <= h_acc:
        return math.sqrt(2.0 * max(0.0, height_m) / va)
    return cr / va + (height_m - h_acc) / cr


@dataclass(frozen=True)
class WatchSettings:
    """The tolerances (see the module's notes for why each is what it is)."""

    speed_ratio: float = 0.9
    hold_s: float = 10.0
    settle_margin_s: float = 3.0
    brake_margin_m: float = 30.0
    climb_ratio: float = 1.2
    climb_margin_s: float = 2.0
    climb_done_m: float = 1.5
    leg_time_ratio: float = 1.10
    leg_time_margin_s: float = 5.0
    steady_spread: float = 0.2
    min_flown_m_s: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_ratio < 1.0:
            raise ValueError(f"speed_ratio must be in (0, 1), got {self.speed_ratio}")
        if not self.hold_s > 0.0:
            raise ValueError(f"hold_s must be > 0, got {self.hold_s}")
        if self.climb_ratio < 1.0 or self.leg_time_ratio < 1.0:
            raise ValueError("climb_ratio and leg_time_ratio must be >= 1")


@dataclass(frozen=True)
class LegPlan:
    """What one leg plans: its index, pad-to-pad time (s) and the leg profile flown."""

    leg_index: int
    planned_travel_s: float
    flight: FlightPhases = DEFAULT_PHASES

    @property
    def planned_climb_m_s(self) -> float:
        """The planned climb rate."""
        return self.flight.climb_rate_m_s

    @property
    def planned_from_takeoff_s(self) -> float:
        """The planned time from the take-off (after arming) to touchdown."""
        return max(0.0, self.planned_travel_s - self.flight.arm_s)


@dataclass(frozen=True)
class Sample:
    """One look at the vehicle (vehicle seconds, metres, m/s).

    ``cruising``: the pilot is in the cruise stage (``False`` during take-off and climb,
    ``None``-free: the caller says); ``commanded_m_s`` the speed last commanded (``None`` when
    none); ``remaining_m`` the distance still to fly along the leg's path.
    """

    vehicle_s: float
    cruising: bool
    commanded_m_s: float | None
    groundspeed_m_s: float
    climb_m_s: float
    rel_alt_m: float
    remaining_m: float
    climbing: bool = False
    """The pilot is in the take-off stage (airborne or about to be)."""
    heading_to: int = 0
    """The node of the path the pilot heads for (a turn over an inner node re-settles)."""


@dataclass(frozen=True)
class PlanNotHeld:
    """The vehicle does not hold the plan of leg ``leg_index`` (``kind``: speed, climb or leg
    time); ``flown_*`` are the estimates of what it flies (``None``: not measured)."""

    leg_index: int
    at_vehicle_s: float
    kind: str
    commanded_m_s: float
    flown_m_s: float | None
    planned_leg_s: float
    projected_leg_s: float | None
    planned_climb_m_s: float
    flown_climb_m_s: float | None = None
    steady: bool = True
    """A ``speed`` run at a steady speed of at least ``min_flown_m_s`` (a speed the vehicle
    holds: it bounds the plan); ``False`` for a stalled or erratic vehicle (a late command, a
    starved companion, a gusty hold): reported, never planned with."""

    def line(self) -> str:
        """One log line, commanded vs achieved."""
        if self.kind == "climb":
            got = "?" if self.flown_climb_m_s is None else f"{self.flown_climb_m_s:.1f}"
            return (
                f"plan not held on leg {self.leg_index + 1} (climb): planned climb "
                f"{self.planned_climb_m_s:.1f} m/s, achieved {got} m/s"
            )
        flown = "?" if self.flown_m_s is None else f"{self.flown_m_s:.1f}"
        proj = "" if self.projected_leg_s is None else f"; leg {self.projected_leg_s:.0f} s"
        return (
            f"plan not held on leg {self.leg_index + 1} ({self.kind}): commanded "
            f"{self.commanded_m_s:.1f} m/s, achieved {flown} m/s{proj} vs "
            f"{self.planned_leg_s:.0f} s planned"
        )

    def short(self, drone_id: int) -> str:
        """A STATUSTEXT (at most 50 characters)."""
        if self.kind == "climb":
            got = "?" if self.flown_climb_m_s is None else f"{self.flown_climb_m_s:.1f}"
            text = f"D{drone_id} plan not held: climb {got}/{self.planned_climb_m_s:.1f}m/s"
        else:
            flown = "?" if self.flown_m_s is None else f"{self.flown_m_s:.1f}"
            text = f"D{drone_id} plan not held: {flown}/{self.commanded_m_s:.1f}m/s"
            if self.kind == "leg time" and self.projected_leg_s is not None:
                text += f" leg {self.projected_leg_s:.0f}/{self.planned_leg_s:.0f}s"
        return text[:50]


@dataclass
class _LegState:
    plan: LegPlan
    takeoff_s: float | None = None
    lifted_s: float | None = None
    climb_rates: list[float] = field(default_factory=list)
    climb_judged: bool = False
    cmd_key: tuple[float, int] | None = None
    cmd_since_s: float = 0.0
    slow_since_s: float | None = None
    slow_speeds: list[tuple[float, float]] = field(default_factory=list)
    late_since_s: float | None = None
    recent: list[tuple[float, float]] = field(default_factory=list)
    fired: set[str] = field(default_factory=set)


class PlanWatch:
    """Judges, sample by sample, whether the vehicle holds the current leg's plan."""

    def __init__(self, settings: WatchSettings | None = None) -> None:
        self.settings = settings or WatchSettings()
        self._leg: _LegState | None = None
        self.events: list[PlanNotHeld] = []
        """Every plan-not-held judgement so far (the report's)."""
        self.samples_dropped = 0
        """Samples with a non-finite or negative field, dropped."""

    @property
    def flown_m_s(self) -> float | None:
        """The lowest speed estimated as flown when the speed did not hold (``None``: held;
        a late leg whose speed held, or an unsteady slow run, does not bound the speed)."""
        xs = [
            e.flown_m_s
            for e in self.events
            if e.kind == "speed" and e.steady and e.flown_m_s is not None
        ]
        return min(xs) if xs else None

    @property
    def flown_climb_m_s(self) -> float | None:
        """The lowest climb rate estimated when the climb did not hold (``None``: held)."""
        xs = [e.flown_climb_m_s for e in self.events if e.flown_climb_m_s is not None]
        return min(xs) if xs else None

    def start_leg(self, plan: LegPlan, vehicle_s: float) -> None:
        """A new leg begins at ``vehicle_s`` (the judgements of the last one are kept)."""
        self._leg = _LegState(plan, cmd_since_s=vehicle_s)

    def observe(self, s: Sample) -> PlanNotHeld | None:
        """Fold one sample in; a :class:`PlanNotHeld` the first time a check fails this leg."""
        leg = self._leg
        if leg is None:
            return None
        vals = (s.vehicle_s, s.groundspeed_m_s, s.climb_m_s, s.rel_alt_m, s.remaining_m)
        if not all(v == v and abs(v) != float("inf") for v in vals) or s.groundspeed_m_s < 0:
            self.samples_dropped += 1
            return None
        if (s.climbing or s.cruising) and leg.takeoff_s is None:
            leg.takeoff_s = s.vehicle_s
        if leg.takeoff_s is not None and leg.lifted_s is None and s.rel_alt_m > 0.5:
            leg.lifted_s = s.vehicle_s
        ev = self._climb(leg, s)
        if ev is None and s.cruising:
            ev = self._cruise(leg, s)
        if ev is not None:
            leg.fired.add(ev.kind)
            self.events.append(ev)
        return ev

    # ------------------------------------------------------------------ checks
    def _climb(self, leg: _LegState, s: Sample) -> PlanNotHeld | None:
        fp, cfg = leg.plan.flight, self.settings
        if leg.climb_judged or leg.takeoff_s is None:
            return None
        top = fp.cruise_alt_m - cfg.climb_done_m
        if leg.lifted_s is None:
            if s.cruising:  # resumed in the air: no climb to judge
                leg.climb_judged = True
            return None  # not off the pad yet: a late take-off is not a slow climb
        if 0.25 * fp.cruise_alt_m <= s.rel_alt_m <= 0.75 * fp.cruise_alt_m:
            leg.climb_rates.append(s.climb_m_s)
        allowed = cfg.climb_ratio * planned_climb_s(top, fp) + cfg.climb_margin_s
        took = s.vehicle_s - leg.lifted_s
        done = s.rel_alt_m >= top or s.cruising
        if not done and took <= allowed:
            return None
        leg.climb_judged = True
        if took <= allowed:
            return None
        rate = statistics.median(leg.climb_rates) if leg.climb_rates else None
        if rate is None and took > 0:
            rate = max(0.0, s.rel_alt_m) / took
        return PlanNotHeld(
            leg.plan.leg_index,
            s.vehicle_s,
            "climb",
            s.commanded_m_s or 0.0,
            None,
            leg.plan.planned_travel_s,
            None,
            fp.climb_rate_m_s,
            rate,
        )

    def _cruise(self, leg: _LegState, s: Sample) -> PlanNotHeld | None:
        fp, cfg = leg.plan.flight, self.settings
        cmd = s.commanded_m_s
        if cmd is None or cmd <= 0.0:
            return None
        if (cmd, s.heading_to) != leg.cmd_key:  # a new speed, or a turn over an inner node
            leg.cmd_key, leg.cmd_since_s = (cmd, s.heading_to), s.vehicle_s
            leg.slow_since_s, leg.slow_speeds, leg.late_since_s = None, [], None
            leg.recent = []
        settled = s.vehicle_s - leg.cmd_since_s >= cmd / fp.accel_m_s2 + cfg.settle_margin_s
        braking = s.remaining_m <= brake_distance_m(cmd, fp) + cfg.brake_margin_m
        if not settled or braking:
            leg.slow_since_s, leg.slow_speeds, leg.late_since_s = None, [], None
            return None
        gs = s.groundspeed_m_s
        leg.recent = [(t, v) for t, v in leg.recent if s.vehicle_s - t <= cfg.hold_s]
        leg.recent.append((s.vehicle_s, gs))
        if "speed" not in leg.fired:
            if gs < cfg.speed_ratio * cmd:
                if leg.slow_since_s is None:
                    leg.slow_since_s = s.vehicle_s
                leg.slow_speeds.append((s.vehicle_s, gs))
                if s.vehicle_s - leg.slow_since_s >= cfg.hold_s:
                    speeds = [v for _, v in leg.slow_speeds]
                    flown = statistics.median(speeds)
                    ev = self._event(leg, s, "speed", cmd, flown)
                    return replace(ev, steady=steady(speeds, cfg.steady_spread, cfg.min_flown_m_s))
            else:
                leg.slow_since_s, leg.slow_speeds = None, []
        if leg.fired & {"leg time", "speed"} or leg.takeoff_s is None:  # speed: the cause
            return None
        v = statistics.median(x for _, x in leg.recent)
        if v <= 0.1:
            return None
        after = brake_excess_s(v, fp) + fp.settle_s + descent_s(fp)
        projected = s.vehicle_s - self._flight_start(leg) + s.remaining_m / v + after
        limit = cfg.leg_time_ratio * leg.plan.planned_from_takeoff_s + cfg.leg_time_margin_s
        if projected <= limit:
            leg.late_since_s = None
            return None
        if leg.late_since_s is None:
            leg.late_since_s = s.vehicle_s
        if s.vehicle_s - leg.late_since_s >= cfg.hold_s:
            return self._event(leg, s, "leg time", cmd, v, projected)
        return None

    @staticmethod
    def _flight_start(leg: _LegState) -> float:
        """Lift-off (else the take-off command): a take-off command late on the pad is the
        companion's delay, not the vehicle's."""
        start = leg.lifted_s if leg.lifted_s is not None else leg.takeoff_s
        assert start is not None
        return start

    def _event(
        self,
        leg: _LegState,
        s: Sample,
        kind: str,
        cmd: float,
        flown: float,
        projected: float | None = None,
    ) -> PlanNotHeld:
        if projected is None and leg.takeoff_s is not None and flown > 0.1:
            fp = leg.plan.flight
            after = brake_excess_s(flown, fp) + fp.settle_s + descent_s(fp)
            projected = s.vehicle_s - self._flight_start(leg) + s.remaining_m / flown + after
        return PlanNotHeld(
            leg.plan.leg_index,
            s.vehicle_s,
            kind,
            cmd,
            round(flown, 3),
            leg.plan.planned_from_takeoff_s + leg.plan.flight.arm_s,
            None if projected is None else projected + leg.plan.flight.arm_s,
            leg.plan.planned_climb_m_s,
        )
