"""ALFA readers: processed CSVs (frames, onset, bad input, folder index), raw and real data."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from companion.features.alfa import (
    PROCESSED_FEATURES,
    LoadReport,
    load_processed_flight,
    load_processed_folder,
)
from companion.features.standardise import stack
from companion.features.vectors import (
    FEATURES,
    IDX,
    FeatureError,
    FlightsIndexError,
)
from companion.features.window import vectors_from_messages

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
