"""What the companion learns from and predicts with (pure): cruise vectors, labels, predictions.

Shared by the live companion (:mod:`companion.app.runtime`) and the offline seeding of earlier
flights (``python -m tools.history``), so old history, new history and the live prediction are
made from the same vectors with the same rules.

* **Cruise vectors.** Training and prediction use the 1-s vectors flown in level cruise
  (horizontal speed >= ``CRUISE_MIN_SPEED_M_S``, vertical speed <= ``CRUISE_MAX_CLIMB_M_S``):
  take-off, landing and the ground (charging at a node) say nothing about a worn motor and would
  only blur the model.
* **Labels** (:func:`companion.features.labels.label_rows`, the project's one labeller). Time
  to failure: ``onset - t`` (exact) for a flight with a recorded soft failure, else the lower
  bound ``end - t`` (censored). Uptime after the failure is labelled, when the failure's
  consumption multiplier ``k`` is known, as :func:`uptime_full_s`: how long a *full* battery
  lasts at base speed with the failure (``100 % / (k * rate)``), the quantity the predictor's
  uptime head is trained on (:func:`forecast_latest` converts it, once, to the consumption
  multiplier the forecast carries); unknown otherwise.
* **Live prediction.** :func:`predict_latest`: the median over the last
  ``PREDICT_WINDOW`` cruise vectors of the model's time to failure, each moved to the time of the
  newest one, with the time (in the window's clock) it refers to; :func:`forecast_latest` makes
  it the drone's :class:`~companion.core.forecast.FailureForecast`.

Examples
--------
>>> from companion.core.energy import PAPER_PROFILE as P
>>> u = uptime_full_s(P, 0.6, 1.8)
>>> round(multiplier_from_uptime(P, 0.6, u), 6)
1.8
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.energy import DroneProfile
from companion.core.forecast import FailureForecast
from companion.core.severity import consumption_pct_per_s
from companion.features.labels import LABEL_UNKNOWN, label_rows
from companion.features.vectors import IDX, FeatureVector
from companion.predict.predictor import History, Predictor

FloatArray = npt.NDArray[np.float64]

CRUISE_MIN_SPEED_M_S = 5.0
"""A vector is cruise when its horizontal speed is at least this."""
CRUISE_MAX_CLIMB_M_S = 1.0
"""... and its vertical speed at most this."""
HEALTHY_TTF_S = 1.0e6
"""Time to failure the leader's report records for a forecast beyond the horizon as made (its
model sees no precursor, :meth:`companion.core.forecast.FailureForecast.gated`): "no failure
predicted"."""
PREDICT_WINDOW = 5
"""Cruise vectors the live prediction takes the median over."""
MODEL_FEATURES: tuple[str, ...] = (
    "vel_d_m_s",
    "lin_acc_x_m_s2",
    "lin_acc_y_m_s2",
    "lin_acc_z_m_s2",
    "aspd_error_m_s",
)
"""Features the mock-domain model is trained on (the others are switched off in its
standardiser): the accelerometer (where a wearing motor shows), vertical speed, and the airspeed
error of a failure that has begun. Velocity north/east, position-like and battery
features describe the route and the payload, not the drone's health."""


def cruise_mask(x: FloatArray) -> npt.NDArray[np.bool_]:
    """Rows of ``x`` (n, FEATURES) flown in level cruise (NaN speeds are not cruise)."""
    x = np.asarray(x, dtype=np.float64).reshape(-1, len(IDX))
    h = np.hypot(x[:, IDX["vel_n_m_s"]], x[:, IDX["vel_e_m_s"]])
    vd = np.abs(x[:, IDX["vel_d_m_s"]])
    with np.errstate(invalid="ignore"):
        out: npt.NDArray[np.bool_] = (h >= CRUISE_MIN_SPEED_M_S) & (vd <= CRUISE_MAX_CLIMB_M_S)
    return out


def model_inputs_only(x: FloatArray) -> FloatArray:
    """``x`` with every feature outside :data:`MODEL_FEATURES` set to NaN (for fitting the
    standardiser of a mock-domain model, which then switches those features off)."""
    out = np.full_like(np.asarray(x, dtype=np.float64), np.nan)
    for name in MODEL_FEATURES:
        out[:, IDX[name]] = x[:, IDX[name]]
    return out


def uptime_full_s(profile: DroneProfile, payload_kg: float, multiplier: float) -> float:
    """Seconds a full battery lasts at base speed with consumption × ``multiplier``."""
    rate = consumption_pct_per_s(profile, profile.base_speed_m_s, payload_kg)
    return 100.0 / (max(1.0, multiplier) * rate)


def multiplier_from_uptime(profile: DroneProfile, payload_kg: float, uptime_s: float) -> float:
    """Inverse of :func:`uptime_full_s` (>= 1; 1 for a non-positive uptime)."""
    if not uptime_s > 0.0:
        return 1.0
    rate = consumption_pct_per_s(profile, profile.base_speed_m_s, payload_kg)
    return max(1.0, 100.0 / (uptime_s * rate))


@dataclass(frozen=True)
class FlightLabel:
    """What is known of one stored flight: its end and, if it soft-failed, onset and multiplier
    (times on the flight's feature clock)."""

    end_s: float
    onset_s: float | None = None
    multiplier: float | None = None


def labelled(
    x: FloatArray,
    t_s: FloatArray,
    flight_of_row: Sequence[str],
    flights: Mapping[str, FlightLabel],
    profile: DroneProfile,
    payload_kg: float,
    *,
    cruise_only: bool = True,
) -> History:
    """Label the rows of one or more flights (see the module docstring); one segment each."""
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    keep = cruise_mask(x) if cruise_only else np.ones(t.size, dtype=bool)
    names = sorted(set(flight_of_row))
    seg = np.asarray([names.index(f) for f in flight_of_row], dtype=np.int64)
    y = np.zeros((t.size, 2))
    kind = np.full((t.size, 2), LABEL_UNKNOWN, dtype=np.int64)
    for k, f in enumerate(names):
        rows = seg == k
        lab = flights.get(f, FlightLabel(float(t[rows].max()) if rows.any() else 0.0))
        m = lab.multiplier
        known = uptime_full_s(profile, payload_kg, m) if m is not None and m > 1.0 else None
        got = label_rows(
            t[rows],
            seen_s=max(lab.end_s, float(t[rows].max())),
            onset_s=lab.onset_s,
            uptime="unknown" if known is None else known,
        )
        y[rows, 0], y[rows, 1] = got.ttf_s, got.uptime_s
        kind[rows, 0], kind[rows, 1] = got.ttf_kind, got.uptime_kind
    return History(x[keep], t[keep], seg[keep], y[keep], kind[keep])


@dataclass(frozen=True)
class LatestPrediction:
    """The model's prediction for the newest cruise vector: time to failure from ``t_s`` (the
    vector's time on the window's clock) and the uptime (see :func:`uptime_full_s`)."""

    ttf_s: float
    uptime_s: float
    t_s: float


def cruise_window(vectors: Sequence[FeatureVector]) -> list[FeatureVector]:
    """The last :data:`PREDICT_WINDOW` cruise vectors of ``vectors``, oldest first (the window
    :func:`predict_latest` predicts from)."""
    picked: list[FeatureVector] = []
    for v in reversed(vectors):
        if bool(cruise_mask(np.asarray(v.values, dtype=np.float64)[None, :])[0]):
            picked.append(v)
            if len(picked) == PREDICT_WINDOW:
                break
    picked.reverse()
    return picked


def predict_latest(
    predictor: Predictor, vectors: Sequence[FeatureVector]
) -> LatestPrediction | None:
    """Prediction from the last :data:`PREDICT_WINDOW` cruise vectors (None without any)."""
    picked = cruise_window(vectors)
    if not picked:
        return None
    out = predictor.predict_history(History.unlabelled(picked))
    last = picked[-1].t_s
    ttf = [float(out[i, 0]) - (last - v.t_s) for i, v in enumerate(picked)]
    return LatestPrediction(
        max(0.0, float(np.median(ttf))), float(np.median(out[:, 1])), float(last)
    )


def forecast_latest(
    latest: LatestPrediction | None,
    drone_id: int,
    origin_vehicle_s: float,
    profile: DroneProfile,
    payload_kg: float,
) -> FailureForecast | None:
    """The model's :class:`~companion.core.forecast.FailureForecast` from its latest prediction
    (the only conversion on the way to the composers): onset ``ttf_s`` after the newest cruise
    vector's vehicle time (``origin_vehicle_s`` + its window time), and the consumption
    multiplier implied by the predicted full-battery uptime (:func:`multiplier_from_uptime`).
    None without a prediction or without a positive uptime (nothing to act upon)."""
    if latest is None or not math.isfinite(latest.ttf_s) or latest.ttf_s < 0.0:
        return None
    if not latest.uptime_s > 0.0:
        return None
    k = multiplier_from_uptime(profile, payload_kg, latest.uptime_s)
    return FailureForecast(drone_id, latest.ttf_s, k, origin_vehicle_s + latest.t_s)
