"""The MAVLink feature window: units, bad input, sentinels, IMU priority, offline merge."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.features.standardise import stack
from companion.features.vectors import (
    IDX,
    N_FEATURES,
    merge_seconds,
)
from companion.features.window import FeatureWindow, vectors_from_messages
from companion.mavlink.dialect import mavlink2

# -- MAVLink window --------------------------------------------------------------------------------


def _att(rate: float) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, rate, 2 * rate, 3 * rate)


def _nav(aspd_cm_s: float) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_nav_controller_output_message(0, 0, 0, 0, 120, 1.5, aspd_cm_s, 4.0)


def test_window_emits_one_vector_per_completed_second_with_converted_units() -> None:
    win = FeatureWindow()
    out = []
    out += win.add(_att(0.1), 100.0)
    out += win.add(_att(0.3), 100.5)
    out += win.add(_nav(250.0), 100.7)
    out += win.add(mavlink2.MAVLink_scaled_pressure_message(0, 973.1, 0.0, 2512), 100.8)
    assert out == []
    out += win.add(_att(1.0), 101.2)  # second 1 starts: second 0 is complete
    assert len(out) == 1
    v = out[0]
    assert v.t_s == 1.0 and v.n_samples == 4
    assert v.get("ang_vel_x_rad_s") == pytest.approx(0.2)
    assert v.get("ang_vel_z_rad_s") == pytest.approx(0.6)
    assert v.get("aspd_error_m_s") == pytest.approx(2.5)  # ArduPlane cm/s -> m/s
    assert v.get("wp_dist_m") == 120.0
    assert v.get("pressure_pa") == pytest.approx(97310.0)
    assert v.get("temperature_c") == pytest.approx(25.12)
    assert math.isnan(v.get("vel_n_m_s"))  # no LOCAL_POSITION_NED: missing, not zero
    tail = win.flush()
    assert len(tail) == 1 and tail[0].t_s == 2.0


def test_window_counts_bad_input_and_never_raises() -> None:
    win = FeatureWindow()
    assert win.add(_att(0.1), 10.0) == []
    win.add(mavlink2.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), 10.1)  # unused type
    win.add(object(), 10.2)  # not a message
    win.add(_att(float("nan")), 10.3)  # NaN value
    win.add(_att(0.1), float("nan"))  # bad time
    win.add(_att(0.2), 11.5)
    win.add(_att(0.5), 10.9)  # late: its second was already emitted
    st = win.stats
    assert st.ignored_type == 2 and st.bad_time == 1 and st.late == 1
    assert st.dropped_values >= 3 and st.emitted == 1


def test_window_battery_sentinels_dropped_and_imu_priority() -> None:
    win = FeatureWindow(origin_s=0.0)
    unknown = mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
    win.add(unknown, 0.1)
    good = mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, 12600, 1530, 76, 0, 0, 0, 0, 0, 0)
    win.add(good, 0.2)
    scaled = mavlink2.MAVLink_scaled_imu2_message(0, 0, 0, -1000, 0, 0, 0, 100, 200, 300)
    highres = mavlink2.MAVLink_highres_imu_message(
        0, 0.0, 0.0, -9.0, 0, 0, 0, 0.4, 0.5, 0.6, 0, 0, 0, 0, 0
    )
    win.add(scaled, 0.3)
    win.add(highres, 0.4)
    (v,) = win.tick(1.5)
    assert v.get("battery_voltage_v") == pytest.approx(12.6)
    assert v.get("battery_current_a") == pytest.approx(15.3)
    assert v.get("battery_remaining_pct") == 76.0
    assert v.get("lin_acc_z_m_s2") == pytest.approx(-9.0)  # HIGHRES_IMU wins over SCALED_IMU2
    assert v.get("mag_x_gauss") == pytest.approx(0.4)
    assert win.tick(1.9) == []


def test_window_matches_offline_merge() -> None:
    rng = np.random.default_rng(1)
    times = np.sort(rng.uniform(0, 5, 40))
    rates = rng.normal(size=40)
    vecs, _ = vectors_from_messages(
        [(_att(float(r)), float(t)) for r, t in zip(rates, times, strict=True)], origin_s=0.0
    )
    x = np.full((40, N_FEATURES), np.nan)
    x[:, IDX["ang_vel_x_rad_s"]] = rates
    x[:, IDX["ang_vel_y_rad_s"]] = 2 * rates
    x[:, IDX["ang_vel_z_rad_s"]] = 3 * rates
    t_end, means, _ = merge_seconds(times, x)
    t_w, x_w = stack(vecs)
    assert t_w.tolist() == t_end.tolist()
    np.testing.assert_allclose(x_w, means, equal_nan=True)
