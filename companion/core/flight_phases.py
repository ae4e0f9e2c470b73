"""The vertical and transition phases of a leg: take-off, climb, acceleration, braking, descent.

One leg (one take-off at a rooftop pad, one landing on the next stop's pad) is flown as

1. **arming** on the pad (``arm_s``: arming, spool-up, the take-off command; no draw);
2. **take-off and climb** to ``cruise_alt_m`` above the rooftop: vertical acceleration
   ``vert_accel_m_s2`` up to ``climb_rate_m_s``, braking at ``brake_fraction × vert_accel_m_s2``
   into the cruise altitude, hovering horizontally;
3. **acceleration** to the first cruise speed at ``accel_m_s2``;
4. the **cruise phases** the composer plans (speeds over the leg's distance);
5. **braking** at ``brake_fraction × accel_m_s2`` to stop over the landing pad;
6. **settling** over the pad (``settle_s``, hovering) until the landing command;
7. **descent** at ``descent_rate_m_s`` and, below ``land_slow_alt_m``, at ``land_rate_m_s`` to
   touchdown.

These are exactly the mock vehicle's kinematics (:mod:`sitl_mock.dynamics` takes its defaults
from :data:`DEFAULT_PHASES`), and the energy is its battery drain: the energy model's
:func:`~companion.core.energy.power_w` at the present airspeed (hover evaluated at
:data:`HOVER_AIRSPEED_M_S`) plus the climb work ``m g v_up / η`` while climbing (no regeneration
while descending), nothing on the ground.

The composers keep planning the cruise phases over the *whole* leg distance; what the phases add
is :func:`before_cruise` (arming + climb + the acceleration's excess over cruising its distance)
and :func:`after_cruise` (the braking's excess + settling + descent), both a
:class:`PhaseBlock` of time and energy. The excess formulation holds while a leg is longer than
the acceleration and braking distances together (about 240 m at 105 km/h; skyway segments are
1.5 km and more). Speed changes within a leg (a base phase then a slower one) are taken as
instantaneous: at 4 m/s² a 105 → 70 km/h change costs under 1.5 s.

Planning within a vehicle's envelope, :func:`companion.core.envelope.phases_within` replaces the
climb, descent and horizontal acceleration with the vehicle's (ArduPilot WPNAV_SPEED_UP/DN,
WPNAV_ACCEL; PX4 MPC_Z_VEL_MAX_UP/DN, MPC_ACC_HOR), and the composers plan with that
(``flight=``). ArduCopter's waypoint controller accelerates and brakes along a jerk-limited
S-curve at WPNAV_ACCEL (``AC_WPNav``: jerk at most WPNAV_JERK, default 1 m/s³,
``calc_scurve_jerk_and_snap``): from rest to ``v`` it takes ``v/a + a/j`` over ``v(v/a + a/j)/2``
metres, ``(v/a + a/j)/2`` longer than cruising them. At the SITL's 5 m/s and 1 m/s² that is
3.0 s against :func:`brake_excess_s`' 3.1 s and :func:`accel_excess_s`' 2.5 s: under 0.5 s a
leg, so the constant-rate braking at ``brake_fraction × accel`` (what the mock flies) is kept
(docs/real_sitl.md, what is left of the leg-time gap).

Examples
--------
>>> from companion.core.energy import PAPER_PROFILE as P
>>> fp = DEFAULT_PHASES
>>> round(climb_s(fp), 3), round(descent_s(fp), 3)
(11.125, 17.667)
>>> round(accel_excess_s(29.0, fp), 3), round(brake_excess_s(29.0, fp), 3)
(3.625, 4.531)
>>> b = before_cruise(P, 0.5, 29.0, fp)
>>> round(b.duration_s, 3)
16.75
>>> a = after_cruise(P, 0.5, 29.0, fp)
>>> round(a.duration_s, 3)
23.198
>>> round(overhead_s(29.0, 29.0, fp), 3)
39.948
>>> b.energy_j > takeoff_energy_j(P, 0.5, fp) > hover_power_w(P, 0.5) * climb_s(fp)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

from companion.core.energy import G_M_S2, DroneProfile, power_w

HOVER_AIRSPEED_M_S = 0.1
"""Airspeed at which hover power is evaluated (the energy model needs a positive speed)."""

_QUAD_STEPS = 64
"""Simpson intervals of the acceleration/braking energy integral (error far below 0.1 %)."""


class FlightPhaseError(ValueError):
    """A meaningless phase profile (non-positive rates, negative times)."""


@dataclass(frozen=True)
class FlightPhases:
    """The vertical/transition profile of every leg (defaults: the mock's and the pilot's).

    ``cruise_alt_m`` is above the rooftop pads (the companion's ``swarm.cruise_alt_m``);
    ``arm_s`` is spent on the pad before lift-off (arming and the take-off command: real
    autopilots take 1-3 s, the demo's companions at 15× speed-up about 1.9 s of vehicle time);
    ``settle_s`` is hovered over the pad between stopping and the start of the descent.
    """

    cruise_alt_m: float = 30.0
    climb_rate_m_s: float = 3.0
    descent_rate_m_s: float = 2.0
    land_rate_m_s: float = 1.0
    land_slow_alt_m: float = 5.0
    vert_accel_m_s2: float = 3.0
    accel_m_s2: float = 4.0
    brake_fraction: float = 0.8
    arm_s: float = 2.0
    settle_s: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise FlightPhaseError(f"{f.name} must be finite, got {v!r}")
        positive = (
            "climb_rate_m_s",
            "descent_rate_m_s",
            "land_rate_m_s",
            "vert_accel_m_s2",
            "accel_m_s2",
            "brake_fraction",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise FlightPhaseError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("cruise_alt_m", "land_slow_alt_m", "arm_s", "settle_s"):
            if getattr(self, name) < 0.0:
                raise FlightPhaseError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.brake_fraction > 1.0:
            raise FlightPhaseError(f"brake_fraction must be <= 1, got {self.brake_fraction!r}")

    @property
    def brake_m_s2(self) -> float:
        """Horizontal deceleration when braking onto a target (v = √(2 b d))."""
        return self.accel_m_s2 * self.brake_fraction

    @property
    def vert_brake_m_s2(self) -> float:
        """Vertical deceleration when braking into the take-off altitude."""
        return self.vert_accel_m_s2 * self.brake_fraction


DEFAULT_PHASES = FlightPhases()
"""The one profile the planners assume and the mock vehicle flies."""


@dataclass(frozen=True)
class PhaseBlock:
    """Time and energy (at the default consumption, multiplier 1) of a part of a leg."""

    duration_s: float
    energy_j: float

    def pct(self, profile: DroneProfile) -> float:
        """The energy as a share of a full battery, in %."""
        return 100.0 * self.energy_j / profile.battery_capacity_j


# --- kinematics ----------------------------------------------------------------------------


def vertical_move_s(
    height_m: float, rate_m_s: float, accel_m_s2: float, brake_m_s2: float
) -> float:
    """Time to move ``height_m`` from rest to rest: accelerate, hold ``rate_m_s``, brake.

    Examples
    --------
    >>> vertical_move_s(30.0, 3.0, 3.0, 2.4)
    11.125
    >>> round(vertical_move_s(1.0, 3.0, 3.0, 2.4), 4)  # too short to reach the rate
    1.2247
    """
    if height_m <= 0.0:
        return 0.0
    ramp = rate_m_s * rate_m_s / (2.0 * accel_m_s2) + rate_m_s * rate_m_s / (2.0 * brake_m_s2)
    if height_m >= ramp:
        return rate_m_s / accel_m_s2 + rate_m_s / brake_m_s2 + (height_m - ramp) / rate_m_s
    peak = math.sqrt(2.0 * height_m * accel_m_s2 * brake_m_s2 / (accel_m_s2 + brake_m_s2))
    return peak / accel_m_s2 + peak / brake_m_s2


def climb_s(fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Take-off from the pad to the cruise altitude (rest to rest)."""
    return vertical_move_s(
        fp.cruise_alt_m, fp.climb_rate_m_s, fp.vert_accel_m_s2, fp.vert_brake_m_s2
    )


def descent_s(fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Descent from the cruise altitude to touchdown.

    The vehicle accelerates (``vert_accel_m_s2``) to the descent rate, slows to the landing rate
    once below ``land_slow_alt_m`` and touches down at that rate (the autopilot's land mode).

    Examples
    --------
    >>> round(descent_s(FlightPhases(cruise_alt_m=4.0)), 4)  # all of it at the landing rate
    4.1667
    """
    h, a = fp.cruise_alt_m, fp.vert_accel_m_s2
    slow = min(fp.land_slow_alt_m, h)
    fast_h = h - slow
    rate_hi = max(fp.descent_rate_m_s, fp.land_rate_m_s)
    rate_lo = fp.land_rate_m_s
    t = 0.0
    v = 0.0
    if fast_h > 0.0:
        t_up = rate_hi / a
        d_up = rate_hi * rate_hi / (2.0 * a)
        if d_up >= fast_h:
            v = math.sqrt(2.0 * a * fast_h)
            t += v / a
        else:
            v = rate_hi
            t += t_up + (fast_h - d_up) / rate_hi
    # below land_slow_alt: change from v to the landing rate (accel limited), then hold it
    dv = abs(v - rate_lo)
    t_ch = dv / a
    d_ch = (v + rate_lo) / 2.0 * t_ch
    if d_ch >= slow:  # cannot settle on the landing rate before touchdown (rare profiles)
        return t + (slow / max((v + rate_lo) / 2.0, 1e-9))
    return t + t_ch + (slow - d_ch) / rate_lo


def accel_excess_s(speed_m_s: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Extra time of accelerating from rest to ``speed_m_s`` over cruising that distance."""
    return speed_m_s / (2.0 * fp.accel_m_s2)


def brake_excess_s(speed_m_s: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Extra time of braking from ``speed_m_s`` to rest over cruising that distance."""
    return speed_m_s / (2.0 * fp.brake_m_s2)


def accel_distance_m(speed_m_s: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Distance covered accelerating from rest to ``speed_m_s``."""
    return speed_m_s * speed_m_s / (2.0 * fp.accel_m_s2)


def brake_distance_m(speed_m_s: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Distance covered braking from ``speed_m_s`` to rest (where braking for a target starts).

    Examples
    --------
    >>> round(brake_distance_m(29.17), 1)
    133.0
    """
    return speed_m_s * speed_m_s / (2.0 * fp.brake_m_s2)


def overhead_s(first_m_s: float, last_m_s: float, fp: FlightPhases = DEFAULT_PHASES) -> float:
    """Time the phases add to a leg whose cruise starts at ``first_m_s`` and ends at
    ``last_m_s`` (independent of the payload)."""
    before = fp.arm_s + climb_s(fp) + accel_excess_s(first_m_s, fp)
    return before + brake_excess_s(last_m_s, fp) + fp.settle_s + descent_s(fp)


# --- energy --------------------------------------------------------------------------------


def hover_power_w(profile: DroneProfile, payload_kg: float) -> float:
    """Power drawn hovering (the energy model at :data:`HOVER_AIRSPEED_M_S`)."""
    return power_w(profile, HOVER_AIRSPEED_M_S, payload_kg)


def climb_work_j(profile: DroneProfile, payload_kg: float, height_m: float) -> float:
    """Electrical energy of lifting the whole drone ``height_m``: ``m g h / η``."""
    mass = profile.body_mass_kg + profile.battery_mass_kg + payload_kg
    return mass * G_M_S2 * max(0.0, height_m) / profile.power_efficiency


def takeoff_energy_j(
    profile: DroneProfile, payload_kg: float, fp: FlightPhases = DEFAULT_PHASES
) -> float:
    """Energy of the take-off and climb: hover power for the climb time plus the climb work."""
    return hover_power_w(profile, payload_kg) * climb_s(fp) + climb_work_j(
        profile, payload_kg, fp.cruise_alt_m
    )


def landing_energy_j(
    profile: DroneProfile, payload_kg: float, fp: FlightPhases = DEFAULT_PHASES
) -> float:
    """Energy of settling over the pad and descending to touchdown (hover power throughout)."""
    return hover_power_w(profile, payload_kg) * (fp.settle_s + descent_s(fp))


@lru_cache(maxsize=8192)
def speed_change_energy_j(
    profile: DroneProfile, payload_kg: float, speed_m_s: float, accel_m_s2: float
) -> float:
    """Energy of a constant-acceleration change between rest and ``speed_m_s``:
    ``(1/a) ∫₀ᵛ P(u) du`` (Simpson's rule, hover power below :data:`HOVER_AIRSPEED_M_S`)."""
    if speed_m_s <= 0.0:
        return 0.0
    n = _QUAD_STEPS
    h = speed_m_s / n
    total = 0.0
    for k in range(n + 1):
        u = max(k * h, HOVER_AIRSPEED_M_S)
        w = 1.0 if k in (0, n) else (4.0 if k % 2 else 2.0)
        total += w * power_w(profile, u, payload_kg)
    return total * h / 3.0 / accel_m_s2


@lru_cache(maxsize=8192)
def before_cruise(
    profile: DroneProfile, payload_kg: float, first_m_s: float, fp: FlightPhases = DEFAULT_PHASES
) -> PhaseBlock:
    """Arming, take-off, climb and the acceleration's excess over cruising its distance.

    The energy excludes what cruising the acceleration distance at ``first_m_s`` would cost
    (that is in the cruise phases, planned over the whole leg distance).
    """
    ex_s = accel_excess_s(first_m_s, fp)
    accel = speed_change_energy_j(profile, payload_kg, first_m_s, fp.accel_m_s2)
    # cruising the acceleration distance v²/2a at v takes v/2a = ex_s
    cruise_equiv = power_w(profile, first_m_s, payload_kg) * ex_s
    energy = takeoff_energy_j(profile, payload_kg, fp) + accel - cruise_equiv
    return PhaseBlock(fp.arm_s + climb_s(fp) + ex_s, energy)


@lru_cache(maxsize=8192)
def after_cruise(
    profile: DroneProfile, payload_kg: float, last_m_s: float, fp: FlightPhases = DEFAULT_PHASES
) -> PhaseBlock:
    """The braking's excess over cruising its distance, settling, descent and touchdown."""
    ex_s = brake_excess_s(last_m_s, fp)
    brake = speed_change_energy_j(profile, payload_kg, last_m_s, fp.brake_m_s2)
    cruise_equiv = power_w(profile, last_m_s, payload_kg) * ex_s
    energy = brake - cruise_equiv + landing_energy_j(profile, payload_kg, fp)
    return PhaseBlock(ex_s + fp.settle_s + descent_s(fp), energy)


def leg_overhead_pct(
    profile: DroneProfile,
    payload_kg: float,
    first_m_s: float,
    last_m_s: float,
    fp: FlightPhases = DEFAULT_PHASES,
) -> float:
    """Battery share (%) the phases add to a leg at the default consumption."""
    b = before_cruise(profile, payload_kg, first_m_s, fp)
    a = after_cruise(profile, payload_kg, last_m_s, fp)
    return b.pct(profile) + a.pct(profile)
