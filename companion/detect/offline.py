"""The detector on recorded flights: choose its settings on training flights, find alarms.

Shared interface (used by the nested prediction experiment):

* :func:`fit_detector` ``(flights, *, seed=0) -> DetectorConfig``: settings chosen on these
  (training) flights only: a fixed grid of channel sets x CUSUM allowance ``k_z`` x threshold
  ``h_z_s``, the objective :func:`objective` (F1 minus a delay penalty), ties to the larger
  threshold. Deterministic (``seed`` is accepted for the interface; the grid has no randomness).
* :func:`alarm_time_s` ``(flight, cfg) -> float | None``: the first alarm of
  :class:`~companion.detect.core.OnlineDetector` run causally over the flight's raw-rate samples
  (``flight.samples``; the 1-s vectors as 1-Hz samples when a loader attached none), on the
  flight's own clock.

Examples
--------
>>> import numpy as np
>>> from companion.features.samples import CH_IDX, CHANNELS, series_from_rows
>>> from companion.features.vectors import N_FEATURES, Flight
>>> t = np.arange(0, 60, 0.05); x = np.full((t.size, len(CHANNELS)), np.nan)
>>> x[:, CH_IDX["aspd_error_m_s"]] = np.sin(t * 7.0) * 0.3 + np.where(t > 40, 4.0, 0.0)
>>> fl = Flight("f", "engine", np.arange(1.0, 61.0), np.zeros((60, N_FEATURES)), 60.0, 40.0,
...             samples=series_from_rows(t, x))
>>> round(alarm_time_s(fl, DetectorConfig(channels=("aspd_error_m_s",))) - 40.0, 2)
0.15
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np

from companion.detect.core import DEFAULT_CHANNELS, RLS_PAIRS, DetectorConfig, OnlineDetector
from companion.detect.metrics import AlarmScores, score_alarms
from companion.features.samples import CHANNELS, SampleSeries, widen
from companion.features.vectors import Flight, FloatArray

RATE_CHANNELS: tuple[str, ...] = ("ang_vel_x_rad_s", "ang_vel_y_rad_s", "ang_vel_z_rad_s")
MOTION_CHANNELS: tuple[str, ...] = (
    "lin_acc_x_m_s2",
    "lin_acc_y_m_s2",
    "lin_acc_z_m_s2",
    "vel_d_m_s",
)
MODEL_CHANNELS: tuple[str, ...] = tuple(RLS_PAIRS)
CHANNEL_SETS: dict[str, tuple[str, ...]] = {
    "residuals": DEFAULT_CHANNELS,
    "residuals+rates": DEFAULT_CHANNELS + RATE_CHANNELS,
    "all": DEFAULT_CHANNELS + RATE_CHANNELS + MOTION_CHANNELS,
    "rls": MODEL_CHANNELS,
    "rls+residuals": MODEL_CHANNELS + DEFAULT_CHANNELS,
    "rls+all": MODEL_CHANNELS + DEFAULT_CHANNELS + RATE_CHANNELS + MOTION_CHANNELS,
}
"""Candidate channel sets, fixed before any evaluation (docs/detection.md)."""
K_GRID: tuple[float, ...] = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
H_GRID: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
STAT_GRID: tuple[tuple[float, float], ...] = (
    (10.0, 30.0),
    (10.0, 120.0),
    (25.0, 120.0),
    (25.0, 300.0),
)
"""(warm-up s, running time constant s) candidates."""
DELAY_PENALTY_PER_S = 0.02
"""Objective = F1 - DELAY_PENALTY_PER_S x mean delay (s): 1 s of delay is worth 0.02 of F1."""

ALL_CHANNELS: tuple[str, ...] = CHANNEL_SETS["rls+all"]


def flight_series(flight: Flight) -> SampleSeries:
    """The flight's raw-rate samples, or its 1-s vectors as 1-Hz samples if it has none."""
    if flight.samples is not None:
        return flight.samples
    x = np.asarray(flight.x, dtype=np.float64)
    return SampleSeries(np.asarray(flight.t_s, dtype=np.float64), widen(x))


def _rows(
    series: SampleSeries, channels: Sequence[str]
) -> Iterator[tuple[float, dict[str, float]]]:
    idx = [(c, series.channels.index(c)) for c in channels if c in series.channels]
    x = series.x
    for i, t in enumerate(series.t_s.tolist()):
        row = x[i]
        yield t, {c: float(row[j]) for c, j in idx if math.isfinite(row[j])}


def alarm_time_s(flight: Flight, cfg: DetectorConfig) -> float | None:
    """First alarm of the online detector run causally over ``flight`` (``None``: no alarm)."""
    det = OnlineDetector(cfg)
    for t, values in _rows(flight_series(flight), cfg.channels):
        if det.feed(values, t) is not None:
            return t
    return None


def score_timeline(flight: Flight, cfg: DetectorConfig) -> tuple[FloatArray, FloatArray]:
    """(times, ``max_channel S``) of the detector over ``flight`` (for plots)."""
    det = OnlineDetector(replace(cfg, h_z_s=math.inf))
    ts: list[float] = []
    ss: list[float] = []
    for t, values in _rows(flight_series(flight), cfg.channels):
        det.feed(values, t)
        ts.append(t)
        ss.append(det.score)
    return np.asarray(ts), np.asarray(ss)


@dataclass(frozen=True)
class Crossings:
    """Per flight and channel, the first time each CUSUM reaches each threshold of H_GRID.

    ``first[c][j]``: first time channel ``c``'s sum reached ``H_GRID[j]`` (``inf``: never),
    for one allowance ``k_z``; ``channel_first`` the same for the alarm's top channel.
    """

    k_z: float
    first: dict[str, tuple[float, ...]]


def crossings(
    flight: Flight, k_grid: Sequence[float] = K_GRID, base: DetectorConfig | None = None
) -> dict[float, Crossings]:
    """Run every candidate channel once (threshold off) and record the threshold crossings.

    The channels' sums are independent of each other and of the threshold, and the running
    statistics do not depend on the allowance, so one pass gives the alarm of any channel set,
    allowance in ``k_grid`` and threshold in :data:`H_GRID` (``min`` over its channels).
    """
    b = base if base is not None else DetectorConfig()
    det = OnlineDetector(replace(b, channels=ALL_CHANNELS, h_z_s=math.inf, hints=()))
    ks = list(k_grid)
    pos = {c: [0.0] * len(ks) for c in ALL_CHANNELS}
    neg = {c: [0.0] * len(ks) for c in ALL_CHANNELS}
    first = {k: {c: [math.inf] * len(H_GRID) for c in ALL_CHANNELS} for k in ks}
    for t, values in _rows(flight_series(flight), ALL_CHANNELS):
        if not values:
            continue
        for c, z, dt in det.zscores(values, t):
            sp, sn = pos[c], neg[c]
            for i, k in enumerate(ks):
                sp[i] = max(0.0, sp[i] + (z - k) * dt)
                sn[i] = max(0.0, sn[i] + (-z - k) * dt)
                s = max(sp[i], sn[i])
                fc = first[k][c]
                for j, h in enumerate(H_GRID):
                    if s < h:
                        break
                    if fc[j] == math.inf:
                        fc[j] = t
    return {k: Crossings(k, {c: tuple(v) for c, v in first[k].items()}) for k in ks}


StatKey = tuple[float, float, float]
"""(warmup_s, tau_s, k_z): one column of the crossing table."""


_TABLES: weakref.WeakKeyDictionary[Flight, dict[StatKey, Crossings]] = weakref.WeakKeyDictionary()


def crossing_table(flight: Flight) -> dict[StatKey, Crossings]:
    """:func:`crossings` for every (warm-up, time constant) of :data:`STAT_GRID` and k of K_GRID.

    Cached per :class:`Flight` object (flights are immutable; the table depends on that flight
    alone, so a cross-validation computes it once per flight, never across flights).
    """
    cached = _TABLES.get(flight)
    if cached is not None:
        return cached
    out: dict[StatKey, Crossings] = {}
    for warmup_s, tau_s in STAT_GRID:
        base = DetectorConfig(warmup_s=warmup_s, tau_s=tau_s)
        for k, cr in crossings(flight, K_GRID, base).items():
            out[(warmup_s, tau_s, k)] = cr
    _TABLES[flight] = out
    return out


def objective(s: AlarmScores) -> float:
    """What :func:`fit_detector` maximises: F1 minus DELAY_PENALTY_PER_S x mean delay."""
    f1 = 0.0 if math.isnan(s.f1) else s.f1
    delay = 0.0 if math.isnan(s.delay_mean_s) else s.delay_mean_s
    return f1 - DELAY_PENALTY_PER_S * delay


def _alarm(cr: Crossings, channels: Sequence[str], j: int) -> tuple[float | None, str]:
    best, top = math.inf, ""
    for c in channels:
        if cr.first[c][j] < best:
            best, top = cr.first[c][j], c
    return (None if best == math.inf else best), top


def fit_from_crossings(
    flights: Sequence[Flight], tables: Sequence[dict[StatKey, Crossings]]
) -> DetectorConfig:
    """:func:`fit_detector` on precomputed :func:`crossing_table` s (one per flight, in order).

    Maximises :func:`objective`; ties go to the larger threshold, then the first candidate in
    grid order (so the choice is deterministic).
    """
    best: tuple[float, float, DetectorConfig, StatKey] | None = None
    keys = sorted(tables[0]) if tables else []
    for key, chans, j in itertools.product(keys, CHANNEL_SETS.values(), range(len(H_GRID))):
        pairs = [
            (f.onset_s, _alarm(t[key], chans, j)[0]) for f, t in zip(flights, tables, strict=True)
        ]
        value = objective(score_alarms(pairs))
        if best is None or (value, H_GRID[j]) > (best[0], best[1]):
            cfg = DetectorConfig(
                channels=chans, k_z=key[2], h_z_s=H_GRID[j], warmup_s=key[0], tau_s=key[1]
            )
            best = (value, H_GRID[j], cfg, key)
    if best is None:
        return DetectorConfig()
    cfg, key = best[2], best[3]
    j = H_GRID.index(cfg.h_z_s)
    votes: dict[str, dict[str, int]] = {}
    for f, tab in zip(flights, tables, strict=True):
        cr = tab[key]
        alarm, top = _alarm(cr, cfg.channels, j)
        if f.onset_s is not None and alarm is not None and alarm >= f.onset_s:
            votes.setdefault(top, {}).setdefault(f.fault, 0)
            votes[top][f.fault] += 1
    hints = tuple((c, max(sorted(v), key=lambda k: v[k])) for c, v in sorted(votes.items()))
    return replace(cfg, hints=hints)


FAMILIES: tuple[str, ...] = (
    "cusum",
    "logit",
    "boost",
    "select",
    "phase",
    "heads",
    "wide",
    "range",
)
"""``cusum``: round 1 (per-flight z-score CUSUM, this module's grid); ``logit``: round 2 run 1
(supervised cross-flight logistic model, :mod:`companion.detect.supervised`); ``boost``: round 2
run 2 (logistic and boosted-tree candidates); ``select``: round 2 run 3 (the family chosen inside
the training folds: round 1's CUSUM or run 1's logistic candidates); ``phase``/``heads``: round 3
runs 1 and 2 (:mod:`companion.detect.phase`: phase features, commanded-descent gate, label
windows 2-10 s; ``heads`` adds engine/surface one-vs-rest heads); ``wide``: round 4 (``phase``
+ feature set ``Y``: the yaw error ALFA ``delta_yaw`` / NAV_CONTROLLER_OUTPUT.nav_bearing)."""
DEFAULT_FAMILY = "phase"
"""The shipped family (round 3 run 1, docs/detection.md; round 1's ``cusum`` until round 3)."""


def fit_detector(
    flights: Sequence[Flight], *, seed: int = 0, family: str = DEFAULT_FAMILY
) -> DetectorConfig:
    """Choose the detector's settings on these (training) flights only.

    ``family`` (:data:`FAMILIES`): round 1's grid search (deterministic, ``seed`` unused) or
    round 2's supervised model (inner folds shuffled by ``seed``).
    """
    if family == "range":
        from companion.detect.range_fit import fit_range_detector

        return fit_range_detector(flights, seed=seed)
    if family in ("phase", "heads", "wide"):
        from companion.detect.phase import fit_phase_detector

        return fit_phase_detector(flights, seed=seed, family=family)
    if family in ("logit", "boost", "select"):
        from companion.detect.supervised import fit_logit_detector

        return fit_logit_detector(flights, seed=seed, family=family)
    if family != "cusum":
        raise ValueError(f"unknown detector family {family!r} (one of {', '.join(FAMILIES)})")
    return fit_from_crossings(flights, [crossing_table(f) for f in flights])


__all__ = [
    "CHANNELS",
    "CHANNEL_SETS",
    "DEFAULT_FAMILY",
    "FAMILIES",
    "DetectorConfig",
    "alarm_time_s",
    "crossings",
    "fit_detector",
    "fit_from_crossings",
    "flight_series",
    "objective",
    "score_timeline",
]
