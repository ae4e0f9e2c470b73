"""One feature pipeline: ALFA processed CSVs, ALFA raw mavros CSVs, MAVLink -> 1-s vectors.

Public API (used by the companion, issue 6, and ``groundlink replay --predict``, issue 7)
-------------------------------------------------------------------------------------------
``FEATURES``
    The ordered feature names (units in the names). Index ``i`` of every vector is ``FEATURES[i]``.
``FeatureVector``
    One 1-second vector: ``t_s`` (end of the 1-s window, seconds since the window origin),
    ``values`` (``len(FEATURES)`` floats, ``NaN`` = the source did not provide that feature in that
    second), ``n_samples`` (messages/rows merged). ``.array()`` gives a float64 numpy copy.
``FeatureWindow``
    The incremental, sans-IO MAVLink path::

        win = FeatureWindow(origin_s=takeoff_s)    # default origin: the first message's time
        for msg, now_s in messages:                # pymavlink message objects, now_s in seconds
            for vec in win.add(msg, now_s):        # 0 or more vectors per call
                recent.append(vec)                 # e.g. predictor.predict(recent) -> ttf_s
        tail = win.flush()                         # the last, partial second (optional)

    ``add`` never raises for bad input: unknown message types are ignored, out-of-range or
    sentinel values are dropped, messages older than the current second are dropped; every case is
    counted in ``win.stats``. ``tick(now_s)`` emits the completed second when no message arrives.
    Time is passed in (``now_s``), never read from a clock: live callers pass a monotonic clock,
    tlog replays the tlog timestamp.
``load_processed_folder(dir)`` / ``load_processed_flight(path, ...)``
    ALFA *processed* CSVs (``flights.csv`` + ``<fault>/<flight>.csv.gz``) -> ``Flight`` objects.
``load_raw_flight(dir)``
    A folder of ALFA *raw* mavros topic CSVs of one flight -> one ``Flight``.
``merge_seconds(t_s, samples)``
    The paper's 1-second range merge (mean per second of the finite samples of each feature).
``flight_labels(flight, reveal_s=None)``
    Labels per vector: time to failure and uptime after failure (seconds), each with a *kind*
    (exact / lower bound / unknown) so censored flights are never given a made-up number.
``Standardiser``
    z-score statistics fitted on training vectors only, serialisable to plain arrays.

Feature sources (MAVLink message.field -> feature; frames and units converted as stated)
---------------------------------------------------------------------------------------
======================  ===============================================  =====================
feature               MAVLink                                          ALFA (mavros topic)
======================  ===============================================  =====================
vel_{n,e,d}_m_s       LOCAL_POSITION_NED vx, vy, vz (NED)              local_position/velocity
                                                                       twist.linear (ENU ->
                                                                       NED: n=y, e=x, d=-z)
ang_vel_{x,y,z}_rad_s ATTITUDE rollspeed/pitchspeed/yawspeed (FRD)     imu/data angular_vel.
                                                                       (FLU -> FRD: x,-y,-z)
lin_acc_{x,y,z}_m_s2  HIGHRES_IMU x/y/zacc (m/s²); else SCALED_IMU,    imu/data linear_acc.
                      RAW_IMU*, SCALED_IMU2, SCALED_IMU3 x/y/zacc      (FLU -> FRD)
                      (mG x 9.80665e-3) (FRD)
mag_{x,y,z}_gauss     HIGHRES_IMU x/y/zmag (gauss); else SCALED_IMU*,  imu/mag magnetic_field
                      RAW_IMU* x/y/zmag (mgauss / 1000) (FRD)          (/1e6: the mavros of
                                                                       ALFA scales mgauss by
                                                                       1000; FLU -> FRD)
pressure_pa           SCALED_PRESSURE press_abs (hPa x 100)            imu/atm_pressure
temperature_c         SCALED_PRESSURE temperature (cdegC / 100)        imu/temperature
alt_error_m           NAV_CONTROLLER_OUTPUT alt_error                  nav_info/errors
aspd_error_m_s        NAV_CONTROLLER_OUTPUT aspd_error x 0.01          nav_info/errors x 0.01
                      (ArduPlane sends cm/s; ``aspd_error_scale``)
xtrack_error_m        NAV_CONTROLLER_OUTPUT xtrack_error               nav_info/errors
wp_dist_m             NAV_CONTROLLER_OUTPUT wp_dist (the distance      nav_info/errors
                      between the ideal and the current location)      wp_dist
battery_voltage_v     SYS_STATUS voltage_battery (mV; 0/65535 =        battery voltage
                      unknown)                                         (0.0 = unknown)
battery_current_a     SYS_STATUS current_battery (cA; -1 = unknown)    battery current
battery_remaining_pct SYS_STATUS battery_remaining (-1 = unknown)      battery percentage
energy_consumed_j     BATTERY_STATUS energy_consumed (hJ x 100)        (none)
======================  ===============================================  =====================

``RAW_IMU*``: ArduPilot fills RAW_IMU with scaled values (mG, mrad/s, mgauss), which is what ALFA's
autopilot did; PX4 sends raw ADC counts, so pass ``raw_imu_scaled=False`` for PX4 vehicles.
When several IMU messages arrive in one second the most preferred source in the order above wins
(checked on ALFA: RAW_IMU reproduces mavros imu/mag exactly).

ALFA *processed* CSVs carry velocity, angular velocity, linear acceleration and the three nav
errors only: magnetic field, pressure, temperature, wp_dist, battery and energy are *missing*
there (``NaN``), never zero. How missing values reach a model is decided in one place,
:class:`Standardiser`: ``transform`` returns z-scores with missing values imputed at the training
mean (z = 0) **and** a presence mask (1 = measured), so the model always sees which values were
imputed; a feature never observed in the training data is switched off entirely (z = 0 and
mask = 0 at inference too), because a model cannot have learnt anything about it.

Labels (seconds)
----------------
For a vector ending at ``t`` in a flight with failure onset ``O`` and end ``D``:
``ttf_s = max(O - t, 0)`` (0 once the failure has started) and ``uptime_s = D - max(t, O)``
(time flown after the failure; the whole post-failure flight time before the onset). A flight
without a failure is right-censored: its time to failure is only known to be ``>= D - t``
(kind ``LOWER``) and its uptime is ``UNKNOWN``. With ``reveal_s`` (the flight seen only up to
``reveal_s``, as in the continual-learning simulation) the same rules give lower bounds before the
onset has been seen. Losses treat ``LOWER`` as a hinge (penalty only below the bound) and ignore
``UNKNOWN``; errors are reported on ``EXACT`` labels only.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

FEATURES: tuple[str, ...] = (
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "ang_vel_x_rad_s",
    "ang_vel_y_rad_s",
    "ang_vel_z_rad_s",
    "lin_acc_x_m_s2",
    "lin_acc_y_m_s2",
    "lin_acc_z_m_s2",
    "mag_x_gauss",
    "mag_y_gauss",
    "mag_z_gauss",
    "pressure_pa",
    "temperature_c",
    "alt_error_m",
    "aspd_error_m_s",
    "xtrack_error_m",
    "wp_dist_m",
    "battery_voltage_v",
    "battery_current_a",
    "battery_remaining_pct",
    "energy_consumed_j",
)
"""Feature names in vector order; the first 18 are the paper's, the last four battery/energy."""

N_FEATURES = len(FEATURES)
IDX: dict[str, int] = {name: i for i, name in enumerate(FEATURES)}

WINDOW_S = 1.0
"""Length of the range-merge window (the paper's 1 second)."""

ASPD_ERROR_SCALE = 0.01
"""ArduPlane reports NAV_CONTROLLER_OUTPUT.aspd_error (and mavros nav_info/errors) in cm/s."""

G_M_S2 = 9.80665

LABEL_EXACT = 0
LABEL_LOWER = 1
LABEL_UNKNOWN = 2


class FeatureError(ValueError):
    """A data file cannot be turned into features (the message names the file and the problem)."""


class FlightsIndexError(FeatureError):
    """A flights folder has no usable ``flights.csv``."""


# --------------------------------------------------------------------------------------------
# Vectors and the 1-s range merge
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureVector:
    """One merged second of telemetry.

    Attributes
    ----------
    t_s : float
        End of the 1-s window, seconds since the origin (flight start or first message).
    values : tuple of float
        ``len(FEATURES)`` values in ``FEATURES`` order; ``NaN`` where the source had no sample.
    n_samples : int
        Number of rows/messages merged into this vector.
    """

    t_s: float
    values: tuple[float, ...]
    n_samples: int

    def array(self) -> FloatArray:
        """The values as a float64 array (``NaN`` = missing)."""
        return np.asarray(self.values, dtype=np.float64)

    def get(self, name: str) -> float:
        """The value of feature ``name`` (``NaN`` if missing)."""
        return self.values[IDX[name]]

    def present(self) -> tuple[bool, ...]:
        """Which features were measured in this second."""
        return tuple(not math.isnan(v) for v in self.values)


def merge_seconds(
    t_s: FloatArray, samples: FloatArray, window_s: float = WINDOW_S
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The paper's range merge: the mean of each feature's finite samples per 1-s window.

    Parameters
    ----------
    t_s : array (n,)
        Sample times in seconds since the origin (need not be sorted; negative times dropped).
    samples : array (n, F)
        Sample values, ``NaN`` where a sample does not carry that feature.

    Returns
    -------
    (t_end_s, means, counts)
        Window end times (k + 1) * window_s for each non-empty window k (ascending), the per-window
        means (``NaN`` where the window had no finite sample of that feature) and the number of
        samples in each window.
    """
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(samples, dtype=np.float64)
    ok = np.isfinite(t) & (t >= 0)
    t, x = t[ok], x[ok]
    if t.size == 0:
        return np.zeros(0), np.zeros((0, x.shape[1])), np.zeros(0, dtype=np.int64)
    k = np.floor(t / window_s).astype(np.int64)
    uniq, inv = np.unique(k, return_inverse=True)
    finite = np.isfinite(x)
    sums = np.zeros((uniq.size, x.shape[1]))
    cnts = np.zeros((uniq.size, x.shape[1]))
    np.add.at(sums, inv, np.where(finite, x, 0.0))
    np.add.at(cnts, inv, finite.astype(np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(cnts > 0, sums / np.maximum(cnts, 1.0), np.nan)
    counts = np.bincount(inv, minlength=uniq.size).astype(np.int64)
    return (uniq + 1).astype(np.float64) * window_s, means, counts


# --------------------------------------------------------------------------------------------
# Flights and labels
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Flight:
    """One flight as 1-s feature vectors plus what is known about its failure.

    Attributes
    ----------
    name, fault : str
        Flight name (file stem) and fault type (``flights.csv`` folder, e.g. ``engine``).
    t_s : array (n,)
        Window end times, seconds since the flight start.
    x : array (n, F)
        Feature values (``NaN`` = missing).
    duration_s : float
        Flight duration (end of the last sample).
    onset_s : float or None
        Failure onset in seconds since the start, ``None`` for a flight without a failure.
    start_utc : str
        Start time (sorts flights chronologically).
    aircraft : str
        Which airframe flew it (``""``: the same one as every other flight, as in ALFA); the
        WCFL simulation never puts two aircraft's flights in one mission.
    """

    name: str
    fault: str
    t_s: FloatArray
    x: FloatArray
    duration_s: float
    onset_s: float | None
    start_utc: str = ""
    aircraft: str = ""

    def vectors(self) -> list[FeatureVector]:
        """The flight as :class:`FeatureVector` objects."""
        return [
            FeatureVector(float(t), tuple(float(v) for v in row), 1)
            for t, row in zip(self.t_s, self.x, strict=True)
        ]


@dataclass(frozen=True, eq=False)
class Labels:
    """Per-vector labels: values in seconds and kinds (``LABEL_EXACT/LOWER/UNKNOWN``)."""

    ttf_s: FloatArray
    ttf_kind: IntArray
    uptime_s: FloatArray
    uptime_kind: IntArray


def flight_labels(flight: Flight, reveal_s: float | None = None) -> Labels:
    """Time-to-failure and uptime labels of every vector of ``flight``.

    Parameters
    ----------
    flight : Flight
    reveal_s : float, optional
        Only what is known at ``reveal_s`` seconds into the flight is used (default: the whole
        flight, i.e. ``duration_s``). Vectors after ``reveal_s`` still get labels computed from
        that knowledge; callers normally use only the revealed ones.
    """
    t = flight.t_s
    end = flight.duration_s
    known = end if reveal_s is None else min(float(reveal_s), end)
    n = t.size
    ttf = np.zeros(n)
    ttf_kind = np.full(n, LABEL_UNKNOWN, dtype=np.int64)
    up = np.zeros(n)
    up_kind = np.full(n, LABEL_UNKNOWN, dtype=np.int64)
    onset = flight.onset_s
    if onset is not None and known >= onset:
        ttf = np.maximum(onset - t, 0.0)
        ttf_kind[:] = LABEL_EXACT
        up = end - np.maximum(t, onset)
        up = np.maximum(up, 0.0) if known >= end else np.maximum(known - np.maximum(t, onset), 0.0)
        up_kind[:] = LABEL_EXACT if known >= end else LABEL_LOWER
    else:
        ttf = np.maximum(known - t, 0.0)
        ttf_kind[:] = LABEL_LOWER
    return Labels(ttf, ttf_kind, up, up_kind)


# --------------------------------------------------------------------------------------------
# CSV reading (shared by the processed and raw loaders)
# --------------------------------------------------------------------------------------------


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
    return Flight(p.name.split(".")[0], fault, t_end, means, duration, onset_s, start_utc)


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
    return Flight(name or root.name, fault, t_end, means, t_end_abs - t0, onset)


# --------------------------------------------------------------------------------------------
# (c) MAVLink messages, incremental and sans-IO
# --------------------------------------------------------------------------------------------

_IMU_PRIORITY = {
    "HIGHRES_IMU": 0,
    "SCALED_IMU": 1,
    "RAW_IMU": 2,
    "SCALED_IMU2": 3,
    "SCALED_IMU3": 4,
}


@dataclass
class WindowStats:
    """Counters of a :class:`FeatureWindow` (all monotonically increasing)."""

    accepted: int = 0
    ignored_type: int = 0
    dropped_values: int = 0
    late: int = 0
    bad_time: int = 0
    emitted: int = 0
    empty_seconds: int = 0


class FeatureWindow:
    """Incremental MAVLink -> 1-s :class:`FeatureVector` merger (sans-IO, no clock).

    Parameters
    ----------
    origin_s : float, optional
        Time 0 of the windows; default the ``now_s`` of the first accepted message.
    window_s : float
        Window length (1 s, the paper's range merge).
    aspd_error_scale : float
        Multiplier turning NAV_CONTROLLER_OUTPUT.aspd_error into m/s (ArduPlane: cm/s -> 0.01).
    raw_imu_scaled : bool
        Treat RAW_IMU as ArduPilot-scaled (mG, mgauss); ``False`` ignores RAW_IMU (PX4 raw ADC).
    """

    def __init__(
        self,
        *,
        origin_s: float | None = None,
        window_s: float = WINDOW_S,
        aspd_error_scale: float = ASPD_ERROR_SCALE,
        raw_imu_scaled: bool = True,
    ) -> None:
        if not window_s > 0:
            raise ValueError("window_s must be positive")
        self.window_s = float(window_s)
        self.origin_s = origin_s
        self.aspd_error_scale = aspd_error_scale
        self.raw_imu_scaled = raw_imu_scaled
        self.stats = WindowStats()
        self._k: int | None = None
        self._sum = np.zeros((5, N_FEATURES))
        self._cnt = np.zeros((5, N_FEATURES))
        self._n = 0

    # -- public -------------------------------------------------------------------------------
    def add(self, msg: Any, now_s: float) -> list[FeatureVector]:
        """Merge one message received at ``now_s``; return the vectors of completed seconds."""
        if not isinstance(now_s, (int, float)) or not math.isfinite(now_s):
            self.stats.bad_time += 1
            return []
        try:
            mtype = str(msg.get_type())
        except Exception:
            self.stats.ignored_type += 1
            return []
        try:
            pairs = self._extract(mtype, msg)
        except (AttributeError, TypeError, ValueError, IndexError):
            self.stats.dropped_values += 1
            return []
        if pairs is None:
            self.stats.ignored_type += 1
            return self.tick(now_s) if self._k is not None else []
        if self.origin_s is None:
            self.origin_s = float(now_s)
        out = self.tick(now_s)
        k = self._index(now_s)
        if k < 0 or (self._k is not None and k < self._k):
            self.stats.late += 1
            return out
        if self._k is None:
            self._k = k
        prio = _IMU_PRIORITY.get(mtype, 0)
        used = False
        for feat, value in pairs:
            if not math.isfinite(value):
                self.stats.dropped_values += 1
                continue
            self._sum[prio, IDX[feat]] += value
            self._cnt[prio, IDX[feat]] += 1
            used = True
        if used:
            self._n += 1
            self.stats.accepted += 1
        return out

    def tick(self, now_s: float) -> list[FeatureVector]:
        """Emit the current second if ``now_s`` is past its end (call on a timer when idle)."""
        if self._k is None or self.origin_s is None or not math.isfinite(now_s):
            return []
        k = self._index(now_s)
        if k <= self._k:
            return []
        out = self._emit()
        self.stats.empty_seconds += max(0, k - self._k - 1)
        self._k = k
        return out

    def flush(self) -> list[FeatureVector]:
        """Emit the current, possibly partial, second (end of a log)."""
        if self._k is None:
            return []
        out = self._emit()
        self._k += 1
        return out

    # -- internals ----------------------------------------------------------------------------
    def _index(self, now_s: float) -> int:
        assert self.origin_s is not None
        return math.floor((float(now_s) - self.origin_s) / self.window_s)

    def _emit(self) -> list[FeatureVector]:
        assert self._k is not None
        if self._n == 0:
            return []
        values = np.full(N_FEATURES, np.nan)
        for f in range(N_FEATURES):
            for p in range(self._cnt.shape[0]):
                if self._cnt[p, f] > 0:
                    values[f] = self._sum[p, f] / self._cnt[p, f]
                    break
        vec = FeatureVector((self._k + 1) * self.window_s, tuple(float(v) for v in values), self._n)
        self._sum[:] = 0.0
        self._cnt[:] = 0.0
        self._n = 0
        self.stats.emitted += 1
        return [vec]

    def _extract(self, mtype: str, m: Any) -> list[tuple[str, float]] | None:
        """(feature, value) pairs of one message, or ``None`` for a type we do not use."""
        if mtype == "LOCAL_POSITION_NED":
            return [("vel_n_m_s", m.vx), ("vel_e_m_s", m.vy), ("vel_d_m_s", m.vz)]
        if mtype == "ATTITUDE":
            return [
                ("ang_vel_x_rad_s", m.rollspeed),
                ("ang_vel_y_rad_s", m.pitchspeed),
                ("ang_vel_z_rad_s", m.yawspeed),
            ]
        if mtype == "HIGHRES_IMU":
            return [
                ("lin_acc_x_m_s2", m.xacc),
                ("lin_acc_y_m_s2", m.yacc),
                ("lin_acc_z_m_s2", m.zacc),
                ("mag_x_gauss", m.xmag),
                ("mag_y_gauss", m.ymag),
                ("mag_z_gauss", m.zmag),
            ]
        if mtype in ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3") or (
            mtype == "RAW_IMU" and self.raw_imu_scaled
        ):
            a = G_M_S2 / 1000.0
            return [
                ("lin_acc_x_m_s2", m.xacc * a),
                ("lin_acc_y_m_s2", m.yacc * a),
                ("lin_acc_z_m_s2", m.zacc * a),
                ("mag_x_gauss", m.xmag / 1000.0),
                ("mag_y_gauss", m.ymag / 1000.0),
                ("mag_z_gauss", m.zmag / 1000.0),
            ]
        if mtype == "SCALED_PRESSURE":
            return [("pressure_pa", m.press_abs * 100.0), ("temperature_c", m.temperature / 100.0)]
        if mtype == "NAV_CONTROLLER_OUTPUT":
            return [
                ("alt_error_m", m.alt_error),
                ("aspd_error_m_s", m.aspd_error * self.aspd_error_scale),
                ("xtrack_error_m", m.xtrack_error),
                ("wp_dist_m", float(m.wp_dist)),
            ]
        if mtype == "SYS_STATUS":
            out: list[tuple[str, float]] = []
            if 0 < m.voltage_battery < 65535:
                out.append(("battery_voltage_v", m.voltage_battery / 1000.0))
            if m.current_battery >= 0:
                out.append(("battery_current_a", m.current_battery / 100.0))
            if 0 <= m.battery_remaining <= 100:
                out.append(("battery_remaining_pct", float(m.battery_remaining)))
            return out
        if mtype == "BATTERY_STATUS":
            out = []
            if m.energy_consumed >= 0:
                out.append(("energy_consumed_j", m.energy_consumed * 100.0))
            return out
        return None


def vectors_from_messages(
    messages: Iterable[tuple[Any, float]], **kwargs: Any
) -> tuple[list[FeatureVector], WindowStats]:
    """Run a :class:`FeatureWindow` over ``(message, now_s)`` pairs (a tlog replay) and flush."""
    win = FeatureWindow(**kwargs)
    out: list[FeatureVector] = []
    for msg, now_s in messages:
        out.extend(win.add(msg, now_s))
    out.extend(win.flush())
    return out, win.stats


def stack(vectors: Sequence[FeatureVector]) -> tuple[FloatArray, FloatArray]:
    """``(t_s, x)`` arrays of a vector sequence."""
    if not vectors:
        return np.zeros(0), np.zeros((0, N_FEATURES))
    return np.array([v.t_s for v in vectors]), np.array([v.values for v in vectors])


# --------------------------------------------------------------------------------------------
# z-score standardisation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Standardiser:
    """z-score statistics of the training vectors (``NaN`` ignored), serialisable.

    Attributes
    ----------
    mean, std : array (F,)
        Per-feature training mean and standard deviation (``std`` 1 where unobserved).
    observed : array (F,) of bool
        Features with at least two finite, non-constant training values; the others are switched
        off (z = 0 and mask = 0) in :meth:`transform`.
    """

    mean: FloatArray
    std: FloatArray
    observed: npt.NDArray[np.bool_]

    @classmethod
    def fit(cls, x: FloatArray) -> Standardiser:
        """Fit on training vectors ``x`` (n, F) with ``NaN`` for missing values."""
        return cls.from_moments(*moments(x))

    @classmethod
    def from_moments(
        cls, count: FloatArray, total: FloatArray, total_sq: FloatArray
    ) -> Standardiser:
        """Build from summed moments (``moments`` of several clients added: federated fit)."""
        n = np.asarray(count, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, total / np.maximum(n, 1.0), 0.0)
            var = np.where(n > 1, (total_sq - n * mean**2) / np.maximum(n - 1.0, 1.0), 0.0)
        std = np.sqrt(np.maximum(var, 0.0))
        observed = (n > 1) & (std > 1e-12 * np.maximum(1.0, np.abs(mean)))
        return cls(mean, np.where(observed, std, 1.0), observed)

    def transform(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(z, mask)``: z-scores with missing/unobserved -> 0 and the presence mask (0/1)."""
        x = np.asarray(x, dtype=np.float64)
        present = np.isfinite(x) & self.observed
        z = np.where(present, (np.nan_to_num(x) - self.mean) / self.std, 0.0)
        return z, present.astype(np.float64)

    def to_arrays(self) -> dict[str, FloatArray]:
        """Plain arrays for ``np.savez``."""
        return {
            "std_mean": self.mean,
            "std_std": self.std,
            "std_observed": self.observed.astype(np.float64),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, Any]) -> Standardiser:
        """Inverse of :meth:`to_arrays` (raises ``FeatureError`` on a shape mismatch)."""
        mean = np.asarray(arrays["std_mean"], dtype=np.float64)
        std = np.asarray(arrays["std_std"], dtype=np.float64)
        obs = np.asarray(arrays["std_observed"]) > 0.5
        if not (mean.shape == std.shape == obs.shape == (N_FEATURES,)):
            raise FeatureError(f"standardiser has {mean.shape} features, expected {N_FEATURES}")
        return cls(mean, std, obs)


def moments(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-feature (count, sum, sum of squares) of the finite values of ``x`` (n, F)."""
    x = np.asarray(x, dtype=np.float64).reshape(-1, N_FEATURES)
    fin = np.isfinite(x)
    v = np.where(fin, x, 0.0)
    return fin.sum(axis=0).astype(np.float64), v.sum(axis=0), (v * v).sum(axis=0)
