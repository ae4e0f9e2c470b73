"""Energy model: the Stolaroff equations, the calibrated paper profile, battery and failures."""

from __future__ import annotations

import math

import pytest

from companion.core.energy import (
    PAPER_PROFILE,
    PHANTOM3_PROFILE,
    EnergyModelError,
    charge_time_s,
    energy_per_metre_j_m,
    flight_energy_j,
    get_profile,
    kmh_to_m_s,
    min_energy_speed_m_s,
    power_w,
    range_m,
)


def test_paper_example_range() -> None:
    # 245,145.6 J / 20 J/m = 12,257.28 m (section IV.B)
    assert PHANTOM3_PROFILE.battery_capacity_j == pytest.approx(245_145.6)
    assert range_m(PHANTOM3_PROFILE.battery_capacity_j, 20.0) == pytest.approx(12_257.28)


def test_induced_speed_solves_its_equation() -> None:
    p = PHANTOM3_PROFILE
    v, payload = 12.0, 0.4
    rho = p.air_density_kg_m3
    cda = p.cd_area_body_m2 + p.cd_area_battery_m2 + p.cd_area_payload_m2_per_kg * payload
    d = 0.5 * rho * v**2 * cda
    w = 9.80665 * (p.body_mass_kg + p.battery_mass_kg + payload)
    alpha = math.atan(d / w)
    t = math.hypot(w, d)
    pw = power_w(p, v, payload)
    v_i = pw * p.power_efficiency / t - v * math.sin(alpha)
    rhs = t / (
        2
        * p.rotor_count
        * rho
        * p.rotor_disk_area_m2
        * math.sqrt((v * math.cos(alpha)) ** 2 + (v * math.sin(alpha) + v_i) ** 2)
    )
    assert v_i == pytest.approx(rhs, rel=1e-6)


def test_hover_limit_matches_momentum_theory() -> None:
    p = PHANTOM3_PROFILE
    w = 9.80665 * (p.body_mass_kg + p.battery_mass_kg)
    hover = w**1.5 / math.sqrt(2 * p.rotor_count * p.air_density_kg_m3 * p.rotor_disk_area_m2)
    assert power_w(p, 1e-3, 0.0) == pytest.approx(hover / p.power_efficiency, rel=1e-3)


def test_paper_profile_operating_point() -> None:
    p = PAPER_PROFILE
    assert p.base_speed_m_s == pytest.approx(kmh_to_m_s(105))
    assert min_energy_speed_m_s(p, p.reference_payload_kg) == pytest.approx(
        kmh_to_m_s(70), abs=0.02
    )
    assert energy_per_metre_j_m(p, p.base_speed_m_s, 0.0) == pytest.approx(20.0)


@pytest.mark.parametrize("payload", [0.0, 0.5, 1.0, 2.5])
def test_energy_per_metre_convex_on_operating_range(payload: float) -> None:
    speeds = [kmh_to_m_s(s) for s in range(20, 121, 5)]
    e = [energy_per_metre_j_m(PAPER_PROFILE, v, payload) for v in speeds]
    second = [e[i - 1] - 2 * e[i] + e[i + 1] for i in range(1, len(e) - 1)]
    assert all(s > 0 for s in second)


def test_faster_than_70_costs_more_per_metre() -> None:
    p = PAPER_PROFILE
    e = [energy_per_metre_j_m(p, kmh_to_m_s(s), p.reference_payload_kg) for s in (70, 85, 105, 120)]
    assert e == sorted(e)


def test_payload_costs_energy() -> None:
    v = PAPER_PROFILE.base_speed_m_s
    assert energy_per_metre_j_m(PAPER_PROFILE, v, 2.5) > energy_per_metre_j_m(PAPER_PROFILE, v, 0.5)


def test_soft_failure_multiplies_consumption_after_onset() -> None:
    assert flight_energy_j(50.0, 100.0) == 5000.0
    assert flight_energy_j(50.0, 100.0, failure_after_s=40.0, failure_multiplier=1.5) == 2000 + 4500
    assert flight_energy_j(50.0, 100.0, failure_after_s=-5.0, failure_multiplier=2.0) == 10000.0
    assert flight_energy_j(50.0, 100.0, failure_after_s=200.0, failure_multiplier=2.0) == 5000.0


def test_charge_time() -> None:
    p = PAPER_PROFILE
    assert charge_time_s(p.battery_capacity_j, p.charger_power_w, 0.0) == pytest.approx(
        245_145.6 / 450.0
    )
    assert charge_time_s(p.battery_capacity_j, p.charger_power_w, 1.0) == 0.0
    with pytest.raises(EnergyModelError):
        charge_time_s(1.0, 0.0, 0.5)


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_speed_is_an_error(speed: float) -> None:
    with pytest.raises(EnergyModelError):
        power_w(PAPER_PROFILE, speed, 0.0)


def test_negative_payload_is_an_error() -> None:
    with pytest.raises(EnergyModelError):
        energy_per_metre_j_m(PAPER_PROFILE, 10.0, -0.1)


def test_unknown_profile_names_known_ones() -> None:
    with pytest.raises(KeyError, match="paper"):
        get_profile("mavic")
