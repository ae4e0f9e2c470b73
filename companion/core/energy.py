"""Multirotor energy model (Stolaroff et al. 2018), battery range and soft-failure consumption.

The model, as written in Stolaroff, Samaras, O'Neill, Lubers, Mitchell & Ceperley, "Energy use and
life cycle greenhouse gas emissions of drones for commercial package delivery", Nature
Communications 9:409 (2018), Methods, eqs. for steady level flight of a multirotor:

* drag            D = ½ ρ V² Σ(C_D·A)  over body, battery and payload
* weight          W = g (m_body + m_battery + m_payload)
* tilt            α = atan(D / W)
* thrust          T = √(W² + D²)
* induced speed   v_i = T / (2 n ρ A_rotor √((V cos α)² + (V sin α + v_i)²))   (solved numerically)
* power           P = T (V sin α + v_i) / η
* energy / metre  E_pm = P / V

(The paper we implement prints E_pm with a misplaced bracket; this is the model it cites.)

Everything here is a pure function of its arguments; results are cached because the composer and
the mock vehicle evaluate the same (speed, payload) pairs many times.

Examples
--------
>>> p = PAPER_PROFILE
>>> round(range_m(p.battery_capacity_j, 20.0), 2)
12257.28
>>> round(energy_per_metre_j_m(p, p.base_speed_m_s, 0.0), 6)
20.0
>>> abs(min_energy_speed_m_s(p, p.reference_payload_kg) - kmh_to_m_s(70.0)) < 0.05
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

G_M_S2 = 9.80665
"""Standard gravity."""

RHO_SEA_LEVEL_KG_M3 = 1.225
"""ISA air density at sea level."""


class EnergyModelError(ValueError):
    """Raised for physically meaningless inputs (negative mass, zero speed, ...)."""


def kmh_to_m_s(speed_kmh: float) -> float:
    """Convert km/h to m/s."""
    return speed_kmh / 3.6


def m_s_to_kmh(speed_m_s: float) -> float:
    """Convert m/s to km/h."""
    return speed_m_s * 3.6


@dataclass(frozen=True)
class DroneProfile:
    """Physical and operating parameters of one drone type.

    Drag areas are C_D·A products in m². The payload drag area grows with the payload mass
    (a package of roughly constant density), ``cd_area_payload_m2_per_kg``.
    """

    name: str
    body_mass_kg: float
    battery_mass_kg: float
    rotor_count: int
    rotor_diameter_m: float
    cd_area_body_m2: float
    cd_area_battery_m2: float
    cd_area_payload_m2_per_kg: float
    power_efficiency: float
    battery_capacity_j: float
    battery_voltage_v: float
    battery_capacity_mah: float
    charger_power_w: float
    max_payload_kg: float
    min_speed_m_s: float
    base_speed_m_s: float
    max_speed_m_s: float
    reference_payload_kg: float = 0.5
    air_density_kg_m3: float = RHO_SEA_LEVEL_KG_M3
    speed_power_scale: float = 1.0
    """Scale of the speed-dependent part of the power, ``P(V) - P(hover)`` (1: the model as
    written); a per-vehicle correction learned from measured consumption
    (:mod:`companion.core.energy_fit`) sets it, with ``power_efficiency`` scaling the rest."""

    @property
    def rotor_disk_area_m2(self) -> float:
        """Area of one rotor disk."""
        return math.pi * (self.rotor_diameter_m / 2.0) ** 2

    def with_drag_scale(self, scale: float) -> DroneProfile:
        """A copy whose three drag areas are multiplied by ``scale``."""
        return replace(
            self,
            cd_area_body_m2=self.cd_area_body_m2 * scale,
            cd_area_battery_m2=self.cd_area_battery_m2 * scale,
            cd_area_payload_m2_per_kg=self.cd_area_payload_m2_per_kg * scale,
        )

    def with_power_scale(
        self, hover_scale: float, speed_scale: float | None = None
    ) -> DroneProfile:
        """A copy drawing ``hover_scale`` times the hover (and climb) power and ``speed_scale``
        (default: the same) times the speed-dependent part ``P(V) - P(hover)``.

        The hover scale divides ``power_efficiency`` (every power and the climb work are
        ``/ η``); the speed term's ratio to it goes in ``speed_power_scale``.

        Examples
        --------
        >>> p = PHANTOM3_PROFILE.with_power_scale(0.5)
        >>> round(power_w(p, 10.0, 0.0) / power_w(PHANTOM3_PROFILE, 10.0, 0.0), 6)
        0.5
        >>> q = PHANTOM3_PROFILE.with_power_scale(1.0, 2.0)
        >>> h = power_w(PHANTOM3_PROFILE, HOVER_SPEED_M_S, 0.0)
        >>> d = power_w(PHANTOM3_PROFILE, 15.0, 0.0) - h
        >>> round(power_w(q, 15.0, 0.0) - (h + 2.0 * d), 9)
        0.0
        """
        speed = hover_scale if speed_scale is None else speed_scale
        for name, v in (("hover", hover_scale), ("speed", speed)):
            if not (math.isfinite(v) and v > 0.0):
                raise EnergyModelError(f"{name} power scale must be positive, got {v!r}")
        return replace(
            self,
            power_efficiency=self.power_efficiency / hover_scale,
            speed_power_scale=self.speed_power_scale * speed / hover_scale,
        )


def _check(profile: DroneProfile, speed_m_s: float, payload_kg: float) -> None:
    if not speed_m_s > 0.0 or not math.isfinite(speed_m_s):
        raise EnergyModelError(f"speed must be positive and finite, got {speed_m_s!r} m/s")
    if payload_kg < 0.0 or not math.isfinite(payload_kg):
        raise EnergyModelError(f"payload must be >= 0 kg, got {payload_kg!r}")


def _induced_speed_m_s(thrust_n: float, speed_m_s: float, alpha_rad: float, k: float) -> float:
    """Solve v_i = T / (k √((V cos α)² + (V sin α + v_i)²)), k = 2 n ρ A, by Newton's method."""
    a = speed_m_s * math.cos(alpha_rad)
    b = speed_m_s * math.sin(alpha_rad)
    c = thrust_n / k
    # f(v) = v * sqrt(a² + (b+v)²) - c, increasing in v >= 0; start at the hover solution.
    v = math.sqrt(c)
    for _ in range(50):
        s = math.sqrt(a * a + (b + v) ** 2)
        f = v * s - c
        df = s + v * (b + v) / s
        step = f / df
        v = max(v - step, 1e-9)
        if abs(step) < 1e-10:
            break
    return v


HOVER_SPEED_M_S = 0.1
"""Airspeed at which hover power is evaluated (the model needs a positive speed; the same
value as :data:`companion.core.flight_phases.HOVER_AIRSPEED_M_S`)."""


@lru_cache(maxsize=65536)
def power_w(profile: DroneProfile, speed_m_s: float, payload_kg: float) -> float:
    """Electrical power drawn in steady level flight at airspeed ``speed_m_s``.

    With ``profile.speed_power_scale`` r != 1 it is ``P_h + r (P(V) - P_h)``, ``P_h`` the
    hover power (:meth:`DroneProfile.with_power_scale`).

    Examples
    --------
    >>> 50.0 < power_w(PHANTOM3_PROFILE, 10.0, 0.0) < 200.0
    True
    """
    _check(profile, speed_m_s, payload_kg)
    p = _model_power_w(profile, speed_m_s, payload_kg)
    r = profile.speed_power_scale
    if r == 1.0:
        return p
    hover = _model_power_w(profile, HOVER_SPEED_M_S, payload_kg)
    return hover + r * (p - hover)


def _model_power_w(profile: DroneProfile, speed_m_s: float, payload_kg: float) -> float:
    """The model as written (Stolaroff et al. 2018), before ``speed_power_scale``."""
    rho = profile.air_density_kg_m3
    cd_area = (
        profile.cd_area_body_m2
        + profile.cd_area_battery_m2
        + profile.cd_area_payload_m2_per_kg * payload_kg
    )
    drag_n = 0.5 * rho * speed_m_s**2 * cd_area
    weight_n = G_M_S2 * (profile.body_mass_kg + profile.battery_mass_kg + payload_kg)
    alpha = math.atan2(drag_n, weight_n)
    thrust_n = math.hypot(weight_n, drag_n)
    k = 2.0 * profile.rotor_count * rho * profile.rotor_disk_area_m2
    v_i = _induced_speed_m_s(thrust_n, speed_m_s, alpha, k)
    return thrust_n * (speed_m_s * math.sin(alpha) + v_i) / profile.power_efficiency


def energy_per_metre_j_m(profile: DroneProfile, speed_m_s: float, payload_kg: float) -> float:
    """Energy per metre flown (J/m) at airspeed ``speed_m_s`` carrying ``payload_kg``.

    Examples
    --------
    >>> e70 = energy_per_metre_j_m(PAPER_PROFILE, kmh_to_m_s(70), 0.5)
    >>> e105 = energy_per_metre_j_m(PAPER_PROFILE, kmh_to_m_s(105), 0.5)
    >>> e70 < e105
    True
    """
    return power_w(profile, speed_m_s, payload_kg) / speed_m_s


def min_energy_speed_m_s(
    profile: DroneProfile, payload_kg: float, lo_m_s: float = 2.0, hi_m_s: float = 45.0
) -> float:
    """Airspeed minimising energy per metre, by golden-section search on [lo, hi]."""
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo_m_s, hi_m_s
    c = b - inv_phi * (b - a)
    d = a + inv_phi * (b - a)
    fc = energy_per_metre_j_m(profile, c, payload_kg)
    fd = energy_per_metre_j_m(profile, d, payload_kg)
    while b - a > 1e-4:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - inv_phi * (b - a)
            fc = energy_per_metre_j_m(profile, c, payload_kg)
        else:
            a, c, fc = c, d, fd
            d = a + inv_phi * (b - a)
            fd = energy_per_metre_j_m(profile, d, payload_kg)
    return (a + b) / 2.0


def range_m(capacity_j: float, energy_per_metre: float) -> float:
    """Distance a battery of ``capacity_j`` covers at ``energy_per_metre`` J/m.

    Examples
    --------
    >>> range_m(245_145.6, 20.0)
    12257.28
    """
    if energy_per_metre <= 0.0:
        raise EnergyModelError(f"energy per metre must be positive, got {energy_per_metre!r}")
    return capacity_j / energy_per_metre


def flight_energy_j(
    power_draw_w: float,
    duration_s: float,
    failure_after_s: float | None = None,
    failure_multiplier: float = 1.0,
) -> float:
    """Energy of a flight of ``duration_s`` at constant ``power_draw_w``.

    A soft failure multiplies consumption by ``failure_multiplier`` from ``failure_after_s``
    (seconds after the start of this flight) on; ``None`` means no failure in this flight and a
    negative value means the failure began before it.

    Examples
    --------
    >>> flight_energy_j(100.0, 10.0)
    1000.0
    >>> flight_energy_j(100.0, 10.0, failure_after_s=5.0, failure_multiplier=2.0)
    1500.0
    """
    if failure_after_s is None or failure_after_s >= duration_s:
        return power_draw_w * duration_s
    healthy_s = max(0.0, failure_after_s)
    return power_draw_w * (healthy_s + failure_multiplier * (duration_s - healthy_s))


def charge_time_s(
    capacity_j: float, charger_power_w: float, from_fraction: float, to_fraction: float = 1.0
) -> float:
    """Time to charge from ``from_fraction`` to ``to_fraction`` of ``capacity_j`` (constant power).

    Examples
    --------
    >>> charge_time_s(1000.0, 10.0, 0.5)
    50.0
    """
    if charger_power_w <= 0.0:
        raise EnergyModelError(f"charger power must be positive, got {charger_power_w!r}")
    gap = max(0.0, min(1.0, to_fraction) - max(0.0, from_fraction))
    return gap * capacity_j / charger_power_w


# --- profiles --------------------------------------------------------------------------------

PHANTOM3_PROFILE = DroneProfile(
    name="phantom3",
    # DJI Phantom 3 Professional specs (dji.com/phantom-3-pro/info): take-off weight 1280 g
    # including the 365 g Intelligent Flight Battery -> body 0.915 kg.
    body_mass_kg=0.915,
    battery_mass_kg=0.365,
    # Quadcopter with 9450 propellers: 9.4 in = 0.2388 m diameter.
    rotor_count=4,
    rotor_diameter_m=9.4 * 0.0254,
    # Stolaroff et al. 2018 (Methods, quadcopter): body C_D 1.49, battery C_D 1; the projected
    # areas below are the Phantom 3's (about 0.29 x 0.29 m top-down frame, 0.1 x 0.06 battery
    # face), payload box C_D 2.2 on about 0.01 m² per kg.
    cd_area_body_m2=1.49 * 0.0135,
    cd_area_battery_m2=1.0 * 0.0015,
    cd_area_payload_m2_per_kg=2.2 * 0.01,
    # Stolaroff et al. 2018 assume an overall power-transfer efficiency of 0.5 for a multirotor.
    power_efficiency=0.5,
    # DJI battery: 4480 mAh x 15.2 V = 68.096 Wh = 245,145.6 J (the paper's figure).
    battery_capacity_j=4480e-3 * 15.2 * 3600.0,
    battery_voltage_v=15.2,
    battery_capacity_mah=4480.0,
    # DJI Phantom 3 charger: 100 W.
    charger_power_w=100.0,
    # The paper's requests: at most 2.5 kg in all, one package per drone.
    max_payload_kg=2.5,
    # DJI: max speed 16 m/s (ATTI mode).
    min_speed_m_s=3.0,
    base_speed_m_s=10.0,
    max_speed_m_s=16.0,
)


def _calibrate_paper_profile() -> DroneProfile:
    """The Phantom 3 airframe flown at the paper's operating point.

    The paper assumes a base speed of 105 km/h (Alphabet Wing), a minimum-energy speed of
    70 km/h, and works its example with a Phantom 3 consuming 20 J/m. With the Phantom 3's real
    drag areas the minimum of E_pm lies near 47 km/h and E_pm at 105 km/h is under 10 J/m, so two
    factors are calibrated, each by bisection:

    1. one scale on all three drag areas, which puts the minimum of E_pm at 70 km/h for the
       reference payload (0.5 kg, the mean package of the request generator); E_pm stays convex
       with the operating range 70-120 km/h after its minimum, as the paper assumes;
    2. the power-transfer efficiency η, which scales power uniformly (so it does not move the
       minimum) to give E_pm = 20 J/m at 105 km/h for the empty drone, the paper's worked
       example (245,145.6 J / 20 J/m = 12,257.28 m); payloads consume more.
    """
    base = replace(
        PHANTOM3_PROFILE,
        name="paper",
        min_speed_m_s=kmh_to_m_s(70.0),
        base_speed_m_s=kmh_to_m_s(105.0),
        max_speed_m_s=kmh_to_m_s(120.0),
        charger_power_w=PAPER_CHARGER_POWER_W,
    )
    target = kmh_to_m_s(70.0)
    lo, hi = 1e-3, 1.0  # smaller drag -> faster optimum
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        v = min_energy_speed_m_s(base.with_drag_scale(mid), base.reference_payload_kg)
        if v > target:
            lo = mid
        else:
            hi = mid
    dragged = base.with_drag_scale(math.sqrt(lo * hi))
    epm_at_base = energy_per_metre_j_m(dragged, dragged.base_speed_m_s, 0.0)
    eta = dragged.power_efficiency * epm_at_base / PAPER_EPM_AT_BASE_J_M
    return replace(dragged, power_efficiency=eta)


PAPER_CHARGER_POWER_W = 450.0
"""Rooftop pad power of the ``paper`` profile (an assumption; the paper gives none).

With DJI's 100 W charger every joule flown at 105 km/h costs more time to recharge than the
faster flight saves (break-even is about 350 W for the reference payload), which would contradict
the paper's premise that speeding up shortens deliveries. 450 W (0-100 % in 9 min) keeps that
premise; the ``phantom3`` profile keeps the real 100 W charger.
"""

LANDING_RESERVE_PCT = 10.0
"""Battery share the planners keep for arrival (landing, go-around); never planned below."""

PAPER_EPM_AT_BASE_J_M = 20.0
"""The paper's example consumption for the Phantom 3 (section IV.B)."""


PAPER_PROFILE = _calibrate_paper_profile()

PROFILES: dict[str, DroneProfile] = {p.name: p for p in (PHANTOM3_PROFILE, PAPER_PROFILE)}


def get_profile(name: str) -> DroneProfile:
    """Look a profile up by name; raise ``KeyError`` naming the known ones."""
    try:
        return PROFILES[name]
    except KeyError:
        raise KeyError(f"unknown drone profile {name!r}; known: {', '.join(PROFILES)}") from None
