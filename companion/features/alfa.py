"""ALFA readers: *processed* CSVs and *raw* mavros topic CSVs -> :class:`Flight` objects.

``load_processed_folder(dir)`` / ``load_processed_flight(path, ...)``
    ALFA *processed* CSVs (``flights.csv`` + ``<fault>/<flight>.csv.gz``) -> ``Flight`` objects.
``load_raw_flight(dir)``
    A folder of ALFA *raw* mavros topic CSVs of one flight -> one ``Flight``.

Frames and units are converted to the MAVLink-side conventions of
:mod:`companion.features.vectors` (ENU -> NED, FLU -> FRD). A file that cannot be read raises
:class:`~companion.features.vectors.FeatureError` naming the file; a folder load skips such
files and records why in its :class:`LoadReport`.

ALFA *processed* CSVs carry velocity, angular velocity, linear acceleration and the three nav
errors only: magnetic field, pressure, temperature, wp_dist, battery and energy are *missing*
there (``NaN``), never zero; :mod:`companion.features.standardise` decides, in one place, how
missing values reach a model.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import zlib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.features.samples import CH_IDX, series_from_rows, unfill, widen, wrap_deg_array
from companion.features.vectors import (
    ASPD_ERROR_SCALE,
    IDX,
    N_FEATURES,
    FeatureError,
    Flight,
    FlightsIndexError,
    FloatArray,
    merge_seconds,
)


@dataclass
class LoadReport:
    """What a folder load did: flights loaded, skipped (with reasons) and warnings."""

    loaded: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "loaded": len(self.loaded),
            "skipped": [{"file": f, "reason": r} for f, r in self.skipped],
            "warnings": list(self.warnings),
        }


def _read_csv(path: Path) -> tuple[list[str], list[list[str]], int]:
    """Header, rows (only rows with the header's field count) and the number of bad rows."""
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rb") as fh:
                raw = fh.read()
        else:
            raw = path.read_bytes()
    except (OSError, EOFError, zlib.error) as exc:
        raise FeatureError(f"{path}: unreadable or truncated file ({exc})") from exc
    text = raw.decode("utf-8", errors="replace")
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise FeatureError(f"{path}: empty file (no header)") from None
    except csv.Error as exc:
        raise FeatureError(f"{path}: malformed CSV ({exc})") from exc
    if not any(h.strip() for h in header):
        raise FeatureError(f"{path}: empty file (no header)")
    rows: list[list[str]] = []
    bad = 0
    try:
        for row in reader:
            if len(row) == len(header):
                rows.append(row)
            elif row:
                bad += 1
    except csv.Error:
        bad += 1
    if not rows:
        raise FeatureError(f"{path}: no data rows")
    return header, rows, bad


def _column(header: list[str], rows: list[list[str]], name: str) -> FloatArray | None:
    """Column ``name`` (first occurrence) as floats; unparsable cells become NaN."""
    try:
        j = header.index(name)
    except ValueError:
        return None
    out = np.empty(len(rows))
    for i, row in enumerate(rows):
        try:
            out[i] = float(row[j]) if row[j] != "" else math.nan
        except ValueError:
            out[i] = math.nan
    return out


def _parse_utc(text: str) -> float:
    """``2018-07-18 19:56:50.900`` (UTC) -> POSIX seconds; NaN if unparsable."""
    try:
        dt = datetime.fromisoformat(text.strip())
    except ValueError:
        return math.nan
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return dt.timestamp()


def _sorted_times(
    path: Path, t_abs: FloatArray, report: LoadReport | None
) -> tuple[FloatArray, npt.NDArray[np.intp]]:
    """Drop unparsable times, sort (stable) and warn about out-of-order rows."""
    good = np.flatnonzero(np.isfinite(t_abs))
    if good.size == 0:
        raise FeatureError(f"{path}: no parsable timestamps")
    if good.size < t_abs.size and report is not None:
        report.warnings.append(f"{path}: {t_abs.size - good.size} rows with bad timestamps dropped")
    order = good[np.argsort(t_abs[good], kind="stable")]
    unsorted = int(np.count_nonzero(np.diff(t_abs[good]) < 0))
    if unsorted and report is not None:
        report.warnings.append(f"{path}: {unsorted} out-of-order timestamps, rows sorted")
    return t_abs[order], order


# --------------------------------------------------------------------------------------------
# (a) ALFA processed CSVs
# --------------------------------------------------------------------------------------------

# feature -> (column, scale); scale -1 flips ENU/FLU axes into NED/FRD.
_PROCESSED_MAP: dict[str, tuple[str, float]] = {
    "vel_n_m_s": ("field.twist.linear.y", 1.0),
    "vel_e_m_s": ("field.twist.linear.x", 1.0),
    "vel_d_m_s": ("field.twist.linear.z", -1.0),
    "ang_vel_x_rad_s": ("field.angular_velocity.x", 1.0),
    "ang_vel_y_rad_s": ("field.angular_velocity.y", -1.0),
    "ang_vel_z_rad_s": ("field.angular_velocity.z", -1.0),
    "lin_acc_x_m_s2": ("field.linear_acceleration.x", 1.0),
    "lin_acc_y_m_s2": ("field.linear_acceleration.y", -1.0),
    "lin_acc_z_m_s2": ("field.linear_acceleration.z", -1.0),
    "alt_error_m": ("field.alt_error", 1.0),
    "aspd_error_m_s": ("field.aspd_error", ASPD_ERROR_SCALE),
    "xtrack_error_m": ("field.xtrack_error", 1.0),
}
# sample-only residual channels (companion.features.samples.EXTRA_CHANNELS) -> column
_PROCESSED_EXTRA: dict[str, str] = {
    "roll_error_deg": "delta_roll",
    "pitch_error_deg": "delta_pitch",
    "yaw_error_deg": "delta_yaw",  # round 4; wrapped to [-180, 180) (ALFA's is not)
}
_WRAPPED: frozenset[str] = frozenset({"yaw_error_deg"})
PROCESSED_FEATURES: tuple[str, ...] = tuple(_PROCESSED_MAP)
"""Features the ALFA processed CSVs provide; all others are missing (NaN) for that source."""

FAILURE_STATUS_COLUMN = "field.data"


def load_processed_flight(
    path: str | Path,
    *,
    fault: str = "",
    onset_s: float | None = None,
    has_failure: bool | None = None,
    start_utc: str = "",
    report: LoadReport | None = None,
) -> Flight:
    """Load one ALFA processed CSV (``.csv`` or ``.csv.gz``) into 1-s vectors.

    Parameters
    ----------
    path : path
    fault : str
        Fault folder name, stored on the flight.
    onset_s : float, optional
        Failure onset from ``flights.csv`` (seconds since the first row). If absent the first
        non-zero ``field.data`` (failure status) is used.
    has_failure : bool, optional
        ``False`` for a no-failure flight (then no onset is looked for).
    report : LoadReport, optional
        Receives warnings (missing feature columns, sorted rows, ...).

    Raises
    ------
    FeatureError
        Unreadable/empty/truncated file, no ``%time`` column, no feature column at all, or a
        failure flight whose onset is unknown.
    """
    p = Path(path)
    header, rows, bad = _read_csv(p)
    if "%time" not in header:
        raise FeatureError(f"{p}: missing column %time")
    if bad and report is not None:
        report.warnings.append(f"{p}: {bad} truncated/malformed rows dropped")
    j = header.index("%time")
    t_abs, order = _sorted_times(p, np.array([_parse_utc(r[j]) for r in rows]), report)
    rows = [rows[i] for i in order]
    t_rel = t_abs - t_abs[0]
    samples = np.full((len(rows), N_FEATURES), np.nan)
    missing: list[str] = []
    for feat, (col, scale) in _PROCESSED_MAP.items():
        values = _column(header, rows, col)
        if values is None:
            missing.append(col)
            continue
        samples[:, IDX[feat]] = values * scale
    if len(missing) == len(_PROCESSED_MAP):
        raise FeatureError(f"{p}: none of the feature columns present")
    if missing and report is not None:
        report.warnings.append(f"{p}: missing columns {', '.join(missing)} (features masked)")
    if has_failure is not False and onset_s is None:
        status = _column(header, rows, FAILURE_STATUS_COLUMN)
        if status is not None:
            hits = np.flatnonzero(np.nan_to_num(status) > 0)
            if hits.size:
                onset_s = float(t_rel[hits[0]])
        if onset_s is None and has_failure:
            raise FeatureError(
                f"{p}: failure flight without an onset "
                f"(no flights.csv onset, no {FAILURE_STATUS_COLUMN})"
            )
    t_end, means, _ = merge_seconds(t_rel, samples)
    duration = float(t_rel[-1]) + 0.05  # rows are 20 Hz: the last row covers 50 ms
    rows_x = widen(samples)
    for ch, col in _PROCESSED_EXTRA.items():
        values = _column(header, rows, col)
        if values is not None:
            rows_x[:, CH_IDX[ch]] = wrap_deg_array(values) if ch in _WRAPPED else values
    return Flight(
        p.name.split(".")[0],
        fault,
        t_end,
        means,
        duration,
        onset_s,
        start_utc,
        samples=series_from_rows(t_rel, unfill(rows_x)),
    )


def _opt_float(text: str | None) -> float | None:
    if text is None or text.strip() == "":
        return None
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def load_processed_folder(folder: str | Path, *, report: LoadReport | None = None) -> list[Flight]:
    """Load every flight listed in ``folder/flights.csv`` (ALFA processed layout).

    Flights whose file is missing or unusable are skipped and recorded in ``report.skipped``.

    Raises
    ------
    FlightsIndexError
        ``flights.csv`` missing, empty or without the ``flight``/``folder`` columns.
    """
    root = Path(folder)
    index = root / "flights.csv"
    if not index.is_file():
        raise FlightsIndexError(f"{index}: not found (a flights folder needs flights.csv)")
    try:
        text = index.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise FlightsIndexError(f"{index}: unreadable ({exc})") from exc
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is None:
        raise FlightsIndexError(f"{index}: empty file")
    for col in ("flight", "folder"):
        if col not in reader.fieldnames:
            raise FlightsIndexError(f"{index}: missing column {col}")
    rep = report if report is not None else LoadReport()
    flights: list[Flight] = []
    for row in reader:
        name = (row.get("flight") or "").strip()
        sub = (row.get("folder") or "").strip()
        if not name or not sub:
            rep.skipped.append((str(index), "row without flight/folder"))
            continue
        candidates = [root / sub / f"{name}.csv.gz", root / sub / f"{name}.csv"]
        path = next((c for c in candidates if c.is_file()), None)
        if path is None:
            rep.skipped.append((str(candidates[0]), "file listed in flights.csv not found"))
            continue
        onset = _opt_float(row.get("failure_onset_s"))
        has_failure = sub != "no_failure" and (row.get("fault") or "") != "no_failure"
        try:
            fl = load_processed_flight(
                path,
                fault=sub,
                onset_s=onset if has_failure else None,
                has_failure=has_failure,
                start_utc=(row.get("start_utc") or "").strip(),
                report=rep,
            )
        except FeatureError as exc:
            rep.skipped.append((str(path), str(exc).removeprefix(f"{path}: ")))
            continue
        if fl.t_s.size < 2:
            rep.skipped.append((str(path), "fewer than 2 seconds of data"))
            continue
        flights.append(fl)
        rep.loaded.append(fl.name)
    return flights


# --------------------------------------------------------------------------------------------
# (b) ALFA raw mavros topic CSVs
# --------------------------------------------------------------------------------------------

# topic suffix -> list of (column, feature, scale)
_RAW_TOPICS: dict[str, list[tuple[str, str, float]]] = {
    "mavros-local_position-velocity": [
        ("field.twist.linear.y", "vel_n_m_s", 1.0),
        ("field.twist.linear.x", "vel_e_m_s", 1.0),
        ("field.twist.linear.z", "vel_d_m_s", -1.0),
    ],
    "mavros-imu-data": [
        ("field.angular_velocity.x", "ang_vel_x_rad_s", 1.0),
        ("field.angular_velocity.y", "ang_vel_y_rad_s", -1.0),
        ("field.angular_velocity.z", "ang_vel_z_rad_s", -1.0),
        ("field.linear_acceleration.x", "lin_acc_x_m_s2", 1.0),
        ("field.linear_acceleration.y", "lin_acc_y_m_s2", -1.0),
        ("field.linear_acceleration.z", "lin_acc_z_m_s2", -1.0),
    ],
    "mavros-imu-mag": [
        ("field.magnetic_field.x", "mag_x_gauss", 1e-6),
        ("field.magnetic_field.y", "mag_y_gauss", -1e-6),
        ("field.magnetic_field.z", "mag_z_gauss", -1e-6),
    ],
    "mavros-imu-atm_pressure": [("field.fluid_pressure", "pressure_pa", 1.0)],
    "mavros-imu-temperature": [("field.temperature", "temperature_c", 1.0)],
    "mavros-nav_info-errors": [
        ("field.alt_error", "alt_error_m", 1.0),
        ("field.aspd_error", "aspd_error_m_s", ASPD_ERROR_SCALE),
        ("field.xtrack_error", "xtrack_error_m", 1.0),
        ("field.wp_dist", "wp_dist_m", 1.0),
    ],
    "mavros-battery": [
        ("field.voltage", "battery_voltage_v", 1.0),
        ("field.current", "battery_current_a", 1.0),
        ("field.percentage", "battery_remaining_pct", 100.0),
    ],
}
RAW_TOPICS: tuple[str, ...] = tuple(_RAW_TOPICS)

# sample-only residual topics: commanded - measured (degrees), see companion.features.samples
_RAW_RESIDUALS: dict[str, str] = {
    "mavros-nav_info-roll": "roll_error_deg",
    "mavros-nav_info-pitch": "pitch_error_deg",
    "mavros-nav_info-yaw": "yaw_error_deg",  # round 4; wrapped to [-180, 180)
}


def _raw_time_s(path: Path, header: list[str], rows: list[list[str]]) -> FloatArray:
    if "%time" not in header:
        raise FeatureError(f"{path}: missing column %time")
    j = header.index("%time")
    out = np.empty(len(rows))
    for i, r in enumerate(rows):
        try:
            out[i] = int(r[j]) * 1e-9
        except ValueError:
            out[i] = math.nan
    return out


def load_raw_flight(
    folder: str | Path, *, fault: str = "", report: LoadReport | None = None
) -> Flight:
    """Load one flight from a folder of ALFA raw mavros topic CSVs (nanosecond ``%time``).

    The origin is the earliest timestamp among the feature topics; the onset is the first
    non-zero message of any ``*failure_status-*.csv`` topic (none: a no-failure flight).
    Battery rows with voltage 0.0 (ALFA logged no battery) are treated as missing.

    Raises
    ------
    FeatureError
        No feature topic found or readable in ``folder``.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FeatureError(f"{root}: not a folder")
    files = sorted(root.glob("*.csv"))
    topics: list[tuple[FloatArray, FloatArray]] = []
    rows_t: list[FloatArray] = []
    rows_x: list[FloatArray] = []
    name = ""
    for suffix, cols in _RAW_TOPICS.items():
        match = [f for f in files if f.stem.endswith("-" + suffix)]
        if not match:
            if report is not None:
                report.warnings.append(f"{root}: no topic {suffix} (features masked)")
            continue
        path = match[0]
        name = name or path.stem[: -len(suffix) - 1]
        try:
            header, rows, bad = _read_csv(path)
            t_abs = _raw_time_s(path, header, rows)
        except FeatureError as exc:
            if report is not None:
                report.warnings.append(f"{exc} (topic ignored)")
            continue
        if bad and report is not None:
            report.warnings.append(f"{path}: {bad} truncated/malformed rows dropped")
        t_abs, order = _sorted_times(path, t_abs, report)
        rows = [rows[i] for i in order]
        samples = np.full((len(rows), N_FEATURES), np.nan)
        for col, feat, scale in cols:
            values = _column(header, rows, col)
            if values is None:
                if report is not None:
                    report.warnings.append(f"{path}: missing column {col} (feature masked)")
                continue
            samples[:, IDX[feat]] = values * scale
        if suffix == "mavros-battery":
            dead = ~(samples[:, IDX["battery_voltage_v"]] > 0)
            samples[dead, IDX["battery_voltage_v"] : IDX["battery_remaining_pct"] + 1] = np.nan
        topics.append((t_abs, samples))
        rows_t.append(t_abs)
        rows_x.append(widen(samples))
    for suffix, ch in _RAW_RESIDUALS.items():
        got = _raw_residual(files, suffix, report)
        if got is not None:
            rows_t.append(got[0])
            x = np.full((got[0].size, len(CH_IDX)), np.nan)
            x[:, CH_IDX[ch]] = wrap_deg_array(got[1]) if ch in _WRAPPED else got[1]
            rows_x.append(x)
    if not topics:
        raise FeatureError(f"{root}: no readable mavros feature topic CSVs")
    t0 = min(float(t[0]) for t, _ in topics)
    t_end_abs = max(float(t[-1]) for t, _ in topics)
    onset: float | None = None
    for f in files:
        if "failure_status-" not in f.stem:
            continue
        try:
            header, rows, _ = _read_csv(f)
            ts = _raw_time_s(f, header, rows)
        except FeatureError as exc:
            raise FeatureError(f"{exc} (failure status needed for labels)") from exc
        status = _column(header, rows, "field.data")
        if status is None:
            raise FeatureError(f"{f}: missing column field.data")
        hits = np.flatnonzero((np.nan_to_num(status) > 0) & np.isfinite(ts))
        if hits.size:
            first = float(np.min(ts[hits])) - t0
            onset = first if onset is None else min(onset, first)
    t_all = np.concatenate([t - t0 for t, _ in topics])
    x_all = np.concatenate([x for _, x in topics])
    t_end, means, _ = merge_seconds(t_all, x_all)
    series = series_from_rows(np.concatenate(rows_t) - t0, np.concatenate(rows_x))
    return Flight(name or root.name, fault, t_end, means, t_end_abs - t0, onset, samples=series)


def _raw_residual(
    files: list[Path], suffix: str, report: LoadReport | None
) -> tuple[FloatArray, FloatArray] | None:
    """(absolute times, commanded - measured) of a raw nav_info topic, ``None`` if unusable."""
    match = [f for f in files if f.stem.endswith("-" + suffix)]
    if not match:
        return None
    try:
        header, rows, _ = _read_csv(match[0])
        t_abs = _raw_time_s(match[0], header, rows)
    except FeatureError as exc:
        if report is not None:
            report.warnings.append(f"{exc} (residual topic ignored)")
        return None
    cmd = _column(header, rows, "field.commanded")
    meas = _column(header, rows, "field.measured")
    if cmd is None or meas is None:
        return None
    return t_abs, cmd - meas
