"""The power-curve fit from measured consumption (companion.core.energy_fit), synthetic data."""

from __future__ import annotations

import math
import random

import pytest

from companion.core.energy import PAPER_PROFILE, PHANTOM3_PROFILE, DroneProfile
from companion.core.energy_fit import (
    UNKNOWN_FIT,
    EnergyFit,
    EnergyFitter,
    FitStats,
    apply_fit,
    estimate,
    power_parts_w,
    swarm_fit,
)

P = PAPER_PROFILE

# (duration s, ground speed m/s, climb m/s, airborne)
LEG_5_M_S = [(5.0, 0.0, 0.0, False), (12.0, 0.0, 2.5, True), (330.0, 5.0, 0.0, True),
             (20.0, 0.0, -1.5, True), (10.0, 0.0, 0.0, False)]  # fmt: skip
SPEEDS = [(5.0, 0.0, 0.0, False), (10.0, 0.0, 3.0, True)] + [
    (60.0, v, 0.0, True) for v in (0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 25.0, 29.0)
] * 2


def fly(
    truth: DroneProfile,
    schedule: list[tuple[float, float, float, bool]],
    *,
    model: DroneProfile = P,
    payload_kg: float = 0.5,
    dt_s: float = 0.5,
    seed: int = 1,
    whole_percent: bool = True,
    fitter: EnergyFitter | None = None,
    t0_s: float = 0.0,
) -> EnergyFitter:
    """Fly ``schedule`` drawing ``truth``'s power; feed what a companion sees to a fitter.

    The battery reports whole percents consumed (ArduPilot's battery_remaining) or a fine
    counter with a little noise; sample times jitter.
    """
    rng = random.Random(seed)
    f = fitter or EnergyFitter()
    used_j, t = 0.0, t0_s
    for dur, v, vz, air in schedule:
        end = t + dur
        while t < end:
            step = dt_s * rng.uniform(0.8, 1.2)
            if air:
                h, s = power_parts_w(truth, v, vz, payload_kg)
                used_j += (h + s) * step
            t += step
            pct = 100.0 * used_j / truth.battery_capacity_j
            seen = math.floor(pct) if whole_percent else pct + rng.gauss(0.0, 0.05)
            f.sample(model, t, seen, air, v + rng.gauss(0.0, 0.05) if air else 0.0, vz, payload_kg)
    return f


def test_mock_like_vehicle_learns_factor_one() -> None:
    fit = estimate(fly(P, LEG_5_M_S).stats)
    assert fit.model == "scale"
    assert fit.hover_scale == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_sitl_like_vehicle_scale_within_two_percent(seed: int) -> None:
    truth = P.with_power_scale(0.42)
    fit = estimate(fly(truth, LEG_5_M_S, seed=seed).stats)
    assert fit.model == "scale"  # one speed flown: the two parts are not separable
    assert fit.hover_scale == pytest.approx(0.42, rel=0.02)
    assert fit.hover_sd is not None and 0.0 < fit.hover_sd < 0.02
    assert fit.intervals > 30
    assert abs(fit.hover_scale - 0.42) < 4.0 * fit.hover_sd + 0.005


def test_fine_counter_with_noise() -> None:
    truth = P.with_power_scale(1.3)
    fit = estimate(fly(truth, LEG_5_M_S, whole_percent=False, seed=4).stats)
    assert fit.hover_scale == pytest.approx(1.3, rel=0.03)


def test_hover_and_speed_terms_separated_when_speeds_vary() -> None:
    truth = PHANTOM3_PROFILE.with_power_scale(0.6, 1.8)
    f = fly(truth, SPEEDS, model=PHANTOM3_PROFILE, payload_kg=0.0, whole_percent=False)
    fit = estimate(f.stats)
    assert fit.model == "hover+speed"
    assert fit.hover_scale == pytest.approx(0.6, rel=0.05)
    assert fit.speed_scale == pytest.approx(1.8, rel=0.1)


def test_one_scale_kept_when_the_truth_is_one_scale_over_many_speeds() -> None:
    truth = PHANTOM3_PROFILE.with_power_scale(0.8)
    f = fly(truth, SPEEDS, model=PHANTOM3_PROFILE, payload_kg=0.0)
    fit = estimate(f.stats)
    assert fit.model == "scale"
    assert fit.hover_scale == pytest.approx(0.8, rel=0.02)


def test_too_little_data_is_unknown_factor_one() -> None:
    f = fly(P.with_power_scale(0.5), [(20.0, 0.0, 2.0, True)])
    fit = estimate(f.stats)
    assert not fit.known and fit.hover_scale == 1.0 and fit.speed_scale == 1.0
    assert apply_fit(P, fit) is P
    assert "unknown" in fit.describe()


def test_nothing_learned_on_the_ground() -> None:
    f = fly(P, [(600.0, 0.0, 0.0, False)])
    assert f.stats.n == 0


def test_charging_realigns_and_a_jump_is_dropped() -> None:
    f = EnergyFitter()
    t = 0.0
    readings = [0, 0, 1, 2, 3, 4, 1, 1, 2, 3, 40, 41]  # a charge, then a 37 % jump
    for pct in readings:
        f.sample(P, t, float(pct), True, 5.0, 0.0, 0.5)
        t += 5.0
    # 1->2->3->4: three intervals; after the charge 1 is not a change: 2->3 one more;
    # the jump 3->40 is out of range, dropped; 40->41 one more
    assert f.stats.n == 5
    assert f.stats.dropped == 1


def test_bad_samples_are_counted_not_raised() -> None:
    f = EnergyFitter()
    f.sample(P, 0.0, 0.0, True, 5.0, 0.0, 0.5)
    f.sample(P, float("nan"), 1.0, True, 5.0, 0.0, 0.5)
    f.sample(P, 10.0, float("inf"), True, 5.0, 0.0, 0.5)
    f.sample(P, 5.0, 1.0, True, float("nan"), float("nan"), 0.5)  # nan speed: hover
    f.sample(P, 1.0, 1.0, True, 5.0, 0.0, 0.5)  # time went back
    assert f.bad_samples == 3
    with pytest.raises(ValueError):
        EnergyFitter(step_pct=0.0)


def test_flights_combine_by_adding_statistics_and_persist() -> None:
    truth = P.with_power_scale(0.5)
    a = fly(truth, LEG_5_M_S, seed=1).stats
    b = fly(truth, LEG_5_M_S, seed=2).stats
    both = estimate(a + b)
    assert both.intervals == a.n + b.n
    assert both.hover_sd is not None and both.hover_sd < estimate(a).hover_sd  # type: ignore[operator]
    assert FitStats.from_dict(a.to_dict()) == a
    for bad in ("x", {"n": "3"}, {"sum_x": float("nan")}, {"n": True}, [1]):
        with pytest.raises(ValueError):
            FitStats.from_dict(bad)


def test_continuing_from_saved_statistics() -> None:
    truth = P.with_power_scale(0.5)
    first = fly(truth, LEG_5_M_S, seed=1)
    again = EnergyFitter(stats=FitStats.from_dict(first.stats.to_dict()))
    fly(truth, LEG_5_M_S, seed=2, fitter=again, t0_s=1000.0)
    assert again.stats.n > first.stats.n
    assert estimate(again.stats).hover_scale == pytest.approx(0.5, rel=0.02)


def test_corrected_profile_predicts_the_measured_consumption() -> None:
    truth = P.with_power_scale(0.42)
    fit = estimate(fly(truth, LEG_5_M_S).stats)
    q = apply_fit(P, fit)
    for v in (0.1, 5.0, 20.0):
        h_t, s_t = power_parts_w(truth, v, 0.0, 0.5)
        h_q, s_q = power_parts_w(q, v, 0.0, 0.5)
        assert h_q + s_q == pytest.approx(h_t + s_t, rel=0.02)


def test_swarm_plans_with_the_hungriest_member() -> None:
    a = EnergyFit("scale", 0.4, 0.4, 0.01, 0.01, 30, 300.0, 150.0, 60.0)
    b = EnergyFit("hover+speed", 0.5, 0.3, 0.01, 0.05, 40, 400.0, 150.0, 60.0)
    s = swarm_fit([a, b])
    assert (s.hover_scale, s.speed_scale) == (0.5, 0.4)
    assert swarm_fit([]) == UNKNOWN_FIT
    assert swarm_fit([a, UNKNOWN_FIT]) == UNKNOWN_FIT  # never measured: the model, for all
