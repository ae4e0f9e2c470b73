"""Feature pipeline: range merge, the MAVLink window, labels, standardiser, loaders, bad input."""

from __future__ import annotations

import gzip
import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2

from companion.features.alfa import (
    PROCESSED_FEATURES,
    LoadReport,
    load_processed_flight,
    load_processed_folder,
)
from companion.features.labels import LABEL_EXACT, LABEL_LOWER, LABEL_UNKNOWN, flight_labels
from companion.features.standardise import Standardiser, moments, stack
from companion.features.vectors import (
    FEATURES,
    IDX,
    N_FEATURES,
    FeatureError,
    Flight,
    FlightsIndexError,
    merge_seconds,
)
from companion.features.window import FeatureWindow, vectors_from_messages

HEADER = (
    "%time,field.angular_velocity.x,field.angular_velocity.y,field.angular_velocity.z,"
    "field.linear_acceleration.x,field.linear_acceleration.y,field.linear_acceleration.z,"
    "field.data,field.twist.linear.x,field.twist.linear.y,field.twist.linear.z,"
    "field.alt_error,field.aspd_error,field.xtrack_error"
)


def _row(t: float, status: int = 0, vx: float = 1.0) -> str:
    sec = 50 + t
    stamp = f"2018-07-18 19:56:{sec:06.3f}" if sec < 60 else f"2018-07-18 19:57:{sec - 60:06.3f}"
    return f"{stamp},0.1,0.2,0.3,1.0,2.0,-9.8,{status},{vx},2.0,0.5,-1.0,250.0,3.0"


def _write(path: Path, lines: list[str], gz: bool = True) -> Path:
    text = "\n".join(lines) + "\n"
    if gz:
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path


def _flight_lines(n: int = 60, onset_row: int | None = 40) -> list[str]:
    return [HEADER] + [
        _row(i * 0.2, 1 if onset_row is not None and i >= onset_row else 0) for i in range(n)
    ]


# -- merge ---------------------------------------------------------------------------------------


def test_merge_seconds_means_finite_samples_per_second() -> None:
    t = np.array([0.1, 0.5, 0.9, 1.2, 3.5])
    x = np.full((5, N_FEATURES), np.nan)
    x[:, 0] = [1.0, 2.0, np.nan, 10.0, 7.0]
    x[0, 1] = 4.0
    t_end, means, counts = merge_seconds(t[::-1], x[::-1])  # order does not matter
    assert t_end.tolist() == [1.0, 2.0, 4.0]
    assert means[:, 0].tolist() == [1.5, 10.0, 7.0]
    assert means[0, 1] == 4.0 and math.isnan(means[1, 1])
    assert counts.tolist() == [3, 1, 1]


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


# -- labels --------------------------------------------------------------------------------------


def _flight(onset: float | None, n: int = 10) -> Flight:
    t = np.arange(1.0, n + 1.0)
    return Flight("f", "engine", t, np.zeros((n, N_FEATURES)), float(n), onset)


def test_labels_failure_flight() -> None:
    lab = flight_labels(_flight(onset=6.0))
    assert lab.ttf_s.tolist() == [5, 4, 3, 2, 1, 0, 0, 0, 0, 0]
    assert lab.uptime_s.tolist() == [4, 4, 4, 4, 4, 4, 3, 2, 1, 0]
    assert (lab.ttf_kind == LABEL_EXACT).all() and (lab.uptime_kind == LABEL_EXACT).all()


def test_labels_censored_before_reveal_and_without_failure() -> None:
    early = flight_labels(_flight(onset=6.0), reveal_s=4.0)
    assert (early.ttf_kind == LABEL_LOWER).all() and (early.uptime_kind == LABEL_UNKNOWN).all()
    assert early.ttf_s[:4].tolist() == [3, 2, 1, 0]
    mid = flight_labels(_flight(onset=6.0), reveal_s=8.0)
    assert (mid.ttf_kind == LABEL_EXACT).all() and (mid.uptime_kind == LABEL_LOWER).all()
    none = flight_labels(_flight(onset=None))
    assert (none.ttf_kind == LABEL_LOWER).all() and (none.uptime_kind == LABEL_UNKNOWN).all()
    assert none.ttf_s[0] == 9.0


# -- standardiser --------------------------------------------------------------------------------


def test_standardiser_masks_missing_and_unobserved_features() -> None:
    rng = np.random.default_rng(0)
    x = np.full((50, N_FEATURES), np.nan)
    x[:, 0] = rng.normal(5.0, 2.0, 50)
    x[:, 1] = 3.0  # constant: carries nothing
    std = Standardiser.fit(x)
    assert std.observed[0] and not std.observed[1] and not std.observed[2]
    probe = np.full((2, N_FEATURES), 1.0)
    probe[1, 0] = np.nan
    z, mask = std.transform(probe)
    assert z[0, 0] == pytest.approx((1.0 - x[:, 0].mean()) / x[:, 0].std(ddof=1))
    assert z[1, 0] == 0.0 and mask[1, 0] == 0.0 and mask[0, 0] == 1.0
    assert (z[:, 1:] == 0).all() and (mask[:, 1:] == 0).all()  # never observed: switched off
    again = Standardiser.from_arrays(std.to_arrays())
    np.testing.assert_array_equal(again.transform(probe)[0], z)


def test_standardiser_from_summed_moments_equals_fit_on_all() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(100.0, 10.0, (80, N_FEATURES))
    a, b = moments(x[:30]), moments(x[30:])
    merged = Standardiser.from_moments(*(p + q for p, q in zip(a, b, strict=True)))
    whole = Standardiser.fit(x)
    np.testing.assert_allclose(merged.mean, whole.mean)
    np.testing.assert_allclose(merged.std, whole.std, rtol=1e-9)


# -- processed loader and bad input --------------------------------------------------------------


def test_processed_flight_features_onset_and_frames(tmp_path: Path) -> None:
    p = _write(tmp_path / "f.csv.gz", _flight_lines())
    fl = load_processed_flight(p, fault="engine")
    assert fl.onset_s == pytest.approx(8.0)  # row 40 at 5 Hz
    assert fl.t_s.tolist() == [float(k) for k in range(1, 13)]
    v = fl.x[0]
    assert v[IDX["vel_n_m_s"]] == 2.0 and v[IDX["vel_e_m_s"]] == 1.0  # ENU -> NED
    assert v[IDX["vel_d_m_s"]] == -0.5
    assert v[IDX["ang_vel_y_rad_s"]] == pytest.approx(-0.2)  # FLU -> FRD
    assert v[IDX["aspd_error_m_s"]] == pytest.approx(2.5)
    for name in FEATURES:
        assert np.isnan(v[IDX[name]]) == (name not in PROCESSED_FEATURES)


def test_processed_flight_bad_input(tmp_path: Path) -> None:
    with pytest.raises(FeatureError, match=r"empty\.csv.*empty"):
        load_processed_flight(_write(tmp_path / "empty.csv", [""], gz=False))
    with pytest.raises(FeatureError, match="missing column %time"):
        load_processed_flight(_write(tmp_path / "notime.csv", ["a,b", "1,2"], gz=False))
    with pytest.raises(FeatureError, match="no data rows"):
        load_processed_flight(_write(tmp_path / "hdr.csv", [HEADER], gz=False))
    good = _write(tmp_path / "g.csv.gz", _flight_lines()).read_bytes()
    (tmp_path / "trunc.csv.gz").write_bytes(good[: len(good) // 2])
    with pytest.raises(FeatureError, match=r"trunc\.csv\.gz: unreadable or truncated"):
        load_processed_flight(tmp_path / "trunc.csv.gz")
    with pytest.raises(FeatureError, match="without an onset"):
        load_processed_flight(
            _write(tmp_path / "noon.csv.gz", _flight_lines(onset_row=None)), has_failure=True
        )


def test_processed_flight_unsorted_nan_and_missing_columns_are_reported(tmp_path: Path) -> None:
    lines = _flight_lines()
    body = lines[1:]
    body[3], body[7] = body[7], body[3]
    body[5] = body[5].replace(",1.0,2.0,0.5,", ",nan,2.0,0.5,")
    body.append("2018-07-18 19:57:30.000,0.1")  # truncated last row
    p = _write(tmp_path / "u.csv", [lines[0], *body], gz=False)
    rep = LoadReport()
    fl = load_processed_flight(p, report=rep)
    assert any("out-of-order" in w for w in rep.warnings)
    assert any("truncated/malformed rows dropped" in w for w in rep.warnings)
    assert np.isfinite(fl.x[:, IDX["vel_e_m_s"]]).all()  # NaN sample ignored in its mean
    cols = HEADER.split(",")
    keep = [i for i, c in enumerate(cols) if c != "field.alt_error"]
    reduced = [",".join(r.split(",")[i] for i in keep) for r in lines]
    rep = LoadReport()
    fl = load_processed_flight(_write(tmp_path / "m.csv", reduced, gz=False), report=rep)
    assert np.isnan(fl.x[:, IDX["alt_error_m"]]).all()
    assert any("missing columns field.alt_error" in w for w in rep.warnings)


def test_processed_folder_index_errors_and_skips(tmp_path: Path) -> None:
    with pytest.raises(FlightsIndexError, match=r"flights\.csv: not found"):
        load_processed_folder(tmp_path)
    (tmp_path / "flights.csv").write_text("name,x\n")
    with pytest.raises(FlightsIndexError, match="missing column flight"):
        load_processed_folder(tmp_path)
    (tmp_path / "engine").mkdir()
    _write(tmp_path / "engine" / "a.csv.gz", _flight_lines())
    (tmp_path / "engine" / "b.csv.gz").write_bytes(b"\x1f\x8b\x08garbage")
    (tmp_path / "flights.csv").write_text(
        "flight,folder,fault,failure_onset_s\n"
        "a,engine,engine_failure,8.0\nb,engine,engine_failure,5\nc,engine,engine_failure,5\n"
    )
    rep = LoadReport()
    flights = load_processed_folder(tmp_path, report=rep)
    assert [f.name for f in flights] == ["a"]
    reasons = dict(rep.skipped)
    assert "truncated" in reasons[str(tmp_path / "engine" / "b.csv.gz")]
    assert "not found" in reasons[str(tmp_path / "engine" / "c.csv.gz")]
    assert rep.as_dict()["loaded"] == 1


# -- real data ------------------------------------------------------------------------------------

from companion.paths import data_dir  # noqa: E402

ALFA = data_dir() / "alfa"
RAW = ALFA / "raw_one_flight"
needs_alfa = pytest.mark.skipif(
    not (ALFA / "processed" / "flights.csv").is_file(), reason="no data"
)


@needs_alfa
def test_real_processed_flight_matches_flights_csv() -> None:
    p = ALFA / "processed" / "engine" / "carbonZ_2018-07-18-15-53-31_1_engine_failure.csv.gz"
    fl = load_processed_flight(p, fault="engine")
    assert fl.onset_s == pytest.approx(116.25, abs=0.06)  # first non-zero field.data
    assert fl.duration_s == pytest.approx(132.25, abs=0.1)
    assert fl.t_s.size == 133


@needs_alfa
def test_real_raw_and_mavlink_paths_agree_with_processed() -> None:
    from companion.features.alfa import load_raw_flight
    from companion.features.mavlink_sources import DecodeStats, iter_alfa_mavlink_csv

    p = ALFA / "processed" / "engine" / "carbonZ_2018-07-18-15-53-31_1_engine_failure.csv.gz"
    proc = load_processed_flight(p)
    raw = load_raw_flight(RAW)
    assert raw.onset_s == pytest.approx(116.26, abs=0.1)
    n = min(proc.t_s.size, raw.t_s.size)
    for name in ("vel_n_m_s", "vel_e_m_s", "ang_vel_y_rad_s", "xtrack_error_m"):
        a, b = proc.x[:n, IDX[name]], raw.x[:n, IDX[name]]
        ok = np.isfinite(a) & np.isfinite(b)
        assert np.corrcoef(a[ok], b[ok])[0, 1] > 0.95, name
    st = DecodeStats()
    files = list(RAW.glob("*mavlink-from.csv"))
    vecs, wstats = vectors_from_messages(iter_alfa_mavlink_csv(files[0], st))
    assert st.bad == 0 and st.decoded == st.frames > 20000
    assert wstats.emitted == len(vecs) >= 130
    _, xm = stack(vecs)
    m = min(xm.shape[0], raw.t_s.size)
    for name in ("vel_n_m_s", "mag_x_gauss", "pressure_pa", "wp_dist_m", "aspd_error_m_s"):
        a, b = raw.x[:m, IDX[name]], xm[:m, IDX[name]]
        ok = np.isfinite(a) & np.isfinite(b)
        close = np.isclose(b[ok], a[ok], rtol=1e-3, atol=1e-3)  # same frames, same second
        assert close.mean() > 0.95, name  # (a frame can fall on either side of a second)


@needs_alfa
def test_real_tlog_decodes_into_vectors() -> None:
    from companion.features.mavlink_sources import DecodeStats, iter_tlog_file

    tlog = data_dir() / "tlogs" / "tlog_data_0.tlog"
    if not tlog.is_file():
        pytest.skip("no tlog")
    st = DecodeStats()
    vecs, _ = vectors_from_messages(iter_tlog_file(tlog, st))
    assert st.decoded == 1426 and st.bad == 0
    assert len(vecs) == 12
    assert all(np.isfinite(v.get("pressure_pa")) for v in vecs)
