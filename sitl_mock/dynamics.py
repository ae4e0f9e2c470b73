"""Point-mass multirotor kinematics: fly toward a target at a commanded speed within limits.

The state is local north/east/up metres from the vehicle's home and the velocity over ground.
Every :meth:`PointMass.step` moves the velocity toward the one that reaches the target (with a
braking profile so the vehicle stops on it) under an acceleration limit, then integrates the
position. An optional constant wind makes airspeed differ from ground speed; a commanded
*airspeed* is turned into the ground speed that gives it along the track.

Examples
--------
>>> pm = PointMass(limits=Limits())
>>> pm.set_target(north_m=0.0, east_m=0.0, up_m=10.0)
>>> for _ in range(200):
...     pm.step(0.05)
>>> round(pm.up_m, 1)
10.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.flight_phases import DEFAULT_PHASES

G_M_S2 = 9.80665

BRAKE_FRACTION = DEFAULT_PHASES.brake_fraction
"""Braking onto a target uses this share of the acceleration limit (v = √(2·f·a·d))."""


@dataclass(frozen=True)
class Limits:
    """Airframe limits of the point mass.

    The defaults are the planners' leg profile, :data:`companion.core.flight_phases.DEFAULT_PHASES`
    (one source of truth: the mock flies exactly the take-off, climb, acceleration, braking and
    descent the composers plan).
    """

    max_speed_m_s: float = 33.0
    max_accel_m_s2: float = DEFAULT_PHASES.accel_m_s2
    climb_rate_m_s: float = DEFAULT_PHASES.climb_rate_m_s
    descent_rate_m_s: float = DEFAULT_PHASES.descent_rate_m_s
    land_rate_m_s: float = DEFAULT_PHASES.land_rate_m_s
    """Final descent speed below :attr:`land_slow_alt_m`."""
    land_slow_alt_m: float = DEFAULT_PHASES.land_slow_alt_m
    max_vert_accel_m_s2: float = DEFAULT_PHASES.vert_accel_m_s2


@dataclass(frozen=True)
class Wind:
    """A constant wind (the direction it blows *toward*, as north/east components)."""

    north_m_s: float = 0.0
    east_m_s: float = 0.0


class PointMass:
    """Kinematic point mass; mutable simulation state (not shared between threads)."""

    def __init__(self, limits: Limits, wind: Wind = Wind()) -> None:
        self.limits = limits
        self.wind = wind
        self.north_m = 0.0
        self.east_m = 0.0
        self.up_m = 0.0
        self.vn_m_s = 0.0
        self.ve_m_s = 0.0
        self.vu_m_s = 0.0
        self.an_m_s2 = 0.0
        self.ae_m_s2 = 0.0
        self.au_m_s2 = 0.0
        self.target_north_m = 0.0
        self.target_east_m = 0.0
        self.target_up_m = 0.0
        self.speed_m_s = 10.0
        """Commanded horizontal speed, as flown (clamped to the limits)."""
        self.requested_m_s = 10.0
        """The speed last asked for (before the clamp; re-applied when the limits change)."""
        self.speed_is_airspeed = False
        self.vertical_rate_m_s: float | None = None
        """Override of the climb/descent rate (None: the limits')."""
        self.hold_vertical = False
        """True while the vertical target is the ground and the final rate applies."""

    # --- commands ------------------------------------------------------------------------------

    def set_target(self, north_m: float, east_m: float, up_m: float) -> None:
        """Fly to this point (local metres from home)."""
        self.target_north_m = north_m
        self.target_east_m = east_m
        self.target_up_m = up_m

    def set_speed(self, speed_m_s: float, airspeed: bool = False) -> None:
        """Commanded horizontal speed, clamped to the airframe's maximum."""
        self.requested_m_s = speed_m_s
        self.speed_m_s = max(0.0, min(speed_m_s, self.limits.max_speed_m_s))
        self.speed_is_airspeed = airspeed

    def hold_here(self) -> None:
        """Target the current position (brake and hover)."""
        self.set_target(self.north_m, self.east_m, self.up_m)

    def stop(self) -> None:
        """Zero all motion at once (on the ground)."""
        self.vn_m_s = self.ve_m_s = self.vu_m_s = 0.0
        self.an_m_s2 = self.ae_m_s2 = self.au_m_s2 = 0.0

    # --- derived quantities --------------------------------------------------------------------

    @property
    def ground_speed_m_s(self) -> float:
        """Horizontal speed over ground."""
        return math.hypot(self.vn_m_s, self.ve_m_s)

    @property
    def air_vn_m_s(self) -> float:
        """North component of the velocity relative to the air."""
        return self.vn_m_s - self.wind.north_m_s

    @property
    def air_ve_m_s(self) -> float:
        """East component of the velocity relative to the air."""
        return self.ve_m_s - self.wind.east_m_s

    @property
    def airspeed_m_s(self) -> float:
        """Horizontal speed relative to the air."""
        return math.hypot(self.air_vn_m_s, self.air_ve_m_s)

    @property
    def horizontal_distance_m(self) -> float:
        """Horizontal distance to the target."""
        return math.hypot(self.target_north_m - self.north_m, self.target_east_m - self.east_m)

    def bearing_to_target_rad(self) -> float:
        """Bearing (from north, clockwise) toward the target; current heading if on it."""
        dn = self.target_north_m - self.north_m
        de = self.target_east_m - self.east_m
        if math.hypot(dn, de) < 1e-6:
            return self.course_rad()
        return math.atan2(de, dn)

    def course_rad(self) -> float:
        """Direction of motion over ground (0 when still)."""
        if self.ground_speed_m_s < 1e-6:
            return 0.0
        return math.atan2(self.ve_m_s, self.vn_m_s)

    def _ground_speed_for(self, un: float, ue: float) -> float:
        """Ground speed along the unit track (un, ue) that gives the commanded speed."""
        if not self.speed_is_airspeed:
            return self.speed_m_s
        wn, we = self.wind.north_m_s, self.wind.east_m_s
        along = un * wn + ue * we
        disc = self.speed_m_s**2 - (wn * wn + we * we) + along * along
        if disc <= 0.0:
            return 0.0
        return max(0.0, along + math.sqrt(disc))

    # --- integration ---------------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance by ``dt_s`` seconds."""
        if dt_s <= 0.0:
            return
        lim = self.limits
        dn = self.target_north_m - self.north_m
        de = self.target_east_m - self.east_m
        dist = math.hypot(dn, de)
        if dist > 1e-3:
            un, ue = dn / dist, de / dist
            cruise = self._ground_speed_for(un, ue)
            # Brake so the vehicle stops on the target: v = sqrt(2 a d).
            v = min(
                cruise, math.sqrt(2.0 * lim.max_accel_m_s2 * BRAKE_FRACTION * dist), dist / dt_s
            )
            want_n, want_e = un * v, ue * v
        else:
            want_n = want_e = 0.0
        dvn, dve = want_n - self.vn_m_s, want_e - self.ve_m_s
        dv = math.hypot(dvn, dve)
        max_dv = lim.max_accel_m_s2 * dt_s
        if dv > max_dv:
            dvn, dve = dvn * max_dv / dv, dve * max_dv / dv
        self.an_m_s2, self.ae_m_s2 = dvn / dt_s, dve / dt_s
        self.vn_m_s += dvn
        self.ve_m_s += dve

        du = self.target_up_m - self.up_m
        if self.vertical_rate_m_s is not None:
            rate = self.vertical_rate_m_s
        elif du >= 0.0:
            rate = lim.climb_rate_m_s
        else:
            rate = lim.land_rate_m_s if self.up_m < lim.land_slow_alt_m else lim.descent_rate_m_s
        brake = math.sqrt(2.0 * lim.max_vert_accel_m_s2 * BRAKE_FRACTION * abs(du))
        want_u = math.copysign(min(rate, brake, abs(du) / dt_s), du)
        if self.hold_vertical and du < 0.0:
            want_u = -rate  # keep descending at the final rate until touchdown
        dvu = want_u - self.vu_m_s
        max_dvu = lim.max_vert_accel_m_s2 * dt_s
        dvu = max(-max_dvu, min(max_dvu, dvu))
        self.au_m_s2 = dvu / dt_s
        self.vu_m_s += dvu

        self.north_m += self.vn_m_s * dt_s
        self.east_m += self.ve_m_s * dt_s
        self.up_m += self.vu_m_s * dt_s
        if self.up_m <= 0.0:
            self.up_m = 0.0
            self.vu_m_s = max(0.0, self.vu_m_s)

    # --- attitude ------------------------------------------------------------------------------

    def attitude_rad(self, drag_accel_m_s2: float, yaw_rad: float) -> tuple[float, float]:
        """Roll and pitch that produce the current acceleration against drag, at ``yaw_rad``.

        ``drag_accel_m_s2`` is the drag force per unit mass opposing the airspeed; the rotors
        tilt to cancel it and to accelerate the mass (multirotor: thrust along body -z).
        """
        air = self.airspeed_m_s
        fn = self.an_m_s2
        fe = self.ae_m_s2
        if air > 1e-6:
            fn += drag_accel_m_s2 * self.air_vn_m_s / air
            fe += drag_accel_m_s2 * self.air_ve_m_s / air
        fu = G_M_S2 + self.au_m_s2
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        forward = fn * c + fe * s
        right = -fn * s + fe * c
        pitch = -math.atan2(forward, fu)
        roll = math.atan2(right * math.cos(pitch), fu)
        return roll, pitch
