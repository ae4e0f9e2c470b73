"""Fitting the supervised (``logit``) detector on training flights: round 2 of docs/detection.md.

:func:`fit_logit_detector` ``(flights, *, seed=0) -> DetectorConfig`` chooses, **on the flights
it is given only**, among the pre-registered candidates (feature set A/B/C x label window W x
CUSUM allowance c x threshold h) by 3 inner folds (fault-stratified, the project's one fold rule
:func:`companion.features.folds.fault_folds` with ``seed``) and the pre-registered rule
(:func:`select_rule`), then refits the chosen model on all the flights. The per-flight feature
traces depend on that flight alone and are cached per :class:`Flight` object.

Examples
--------
>>> rows = [(0.5, 0.95, 1.2, 0.1), (0.8, 0.92, 1.0, 0.1), (0.5, 0.99, 0.5, 2.0)]
>>> select_rule(rows)
1
"""

from __future__ import annotations

import math
import warnings
import weakref
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from companion.detect.core import DetectorConfig
from companion.detect.features import (
    BASE_CHANNELS,
    FEATURE_INDEX,
    FEATURE_SETS,
    FEATURES,
    WIDE_CHANNELS,
    FeatureTracker,
    channel_of,
)
from companion.detect.logit import DT_MAX_S, FaultModel, LogitModel, fit_logistic
from companion.detect.metrics import score_alarms
from companion.detect.offline import H_GRID as CUSUM_H
from companion.detect.offline import _alarm, crossing_table, fit_from_crossings, flight_series
from companion.detect.trees import TreeModel, fit_trees
from companion.features.folds import fault_folds
from companion.features.vectors import Flight, FloatArray

WARMUP_S = 25.0
W_GRID: tuple[float, ...] = (4.0, 10.0)
C_GRID: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0)
H_GRID: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
LAM = 1.0
INNER_FOLDS = 3
MIN_PRECISION = 0.90
DELAY_PENALTY_PER_S = 0.02
SETS: tuple[str, ...] = ("A", "B", "C")
TREE_ROW_STEP = 4
"""Candidate D trains on every 4th feature row (20-Hz ALFA rows -> 5 Hz), for speed only."""


@dataclass(frozen=True)
class Trace:
    """A flight's online features at every sample after the warm-up (what the scorer sees)."""

    t_s: FloatArray
    x: FloatArray


BoolArray = npt.NDArray[np.bool_]
Crossed = dict[tuple[float, float], float | None]
"""``(allowance c, threshold h) -> first alarm time`` (``None``: no alarm)."""

_TRACES: weakref.WeakKeyDictionary[Flight, Trace] = weakref.WeakKeyDictionary()


def _rows(flight: Flight) -> Iterator[tuple[float, dict[str, float]]]:
    series = flight_series(flight)
    idx = [(c, series.channels.index(c)) for c in WIDE_CHANNELS if c in series.channels]
    for i, t in enumerate(series.t_s.tolist()):
        row = series.x[i]
        yield t, {c: float(row[j]) for c, j in idx if math.isfinite(row[j])}


def feature_trace(flight: Flight) -> Trace:
    """The flight's feature rows (cached per flight; depends on that flight alone)."""
    got = _TRACES.get(flight)
    if got is not None:
        return got
    tr = FeatureTracker(warmup_s=WARMUP_S)
    ts: list[float] = []
    xs: list[list[float]] = []
    last: float | None = None
    for t, values in _rows(flight):
        if last is not None and t < last:
            continue
        last = t
        tr.update(values, t)
        if tr.warm(t):
            ts.append(t)
            xs.append(tr.values())
    n_feat = len(FEATURES)
    out = Trace(np.asarray(ts), np.asarray(xs).reshape(len(xs), n_feat))
    _TRACES[flight] = out
    return out


def first_crossings(t_s: FloatArray, lo: FloatArray, gate: BoolArray | None = None) -> Crossed:
    """``(c, h) -> first alarm time`` of the log-odds CUSUM (as :class:`ModelScorer`).

    ``gate``: rows where the CUSUM only drains (round 3's commanded-descent gate)."""
    out: Crossed = {}
    tl = t_s.tolist()
    ll = lo.tolist()
    gl = [False] * len(tl) if gate is None else gate.tolist()
    for c in C_GRID:
        s = 0.0
        first: list[float | None] = [None] * len(H_GRID)
        todo = len(H_GRID)
        for i in range(1, len(tl)):
            dt = min(max(tl[i] - tl[i - 1], 0.0), DT_MAX_S)
            inc = (ll[i] - c) * dt
            if gl[i]:
                inc = min(inc, 0.0)
            s = max(0.0, s + inc)
            for j, h in enumerate(H_GRID):
                if s < h:
                    break
                if first[j] is None:
                    first[j] = tl[i]
                    todo -= 1
            if not todo:
                break
        for j, h in enumerate(H_GRID):
            out[(c, h)] = first[j]
    return out


def _training_rows(
    flights: Sequence[Flight],
    names: Sequence[str],
    w_s: float,
    positive: Callable[[Flight], bool] | None = None,
) -> tuple[FloatArray, FloatArray]:
    cols = [FEATURE_INDEX[n] for n in names]
    xs, ys = [], []
    for f in flights:
        tr = feature_trace(f)
        if tr.t_s.size == 0:
            continue
        if f.onset_s is None:
            keep = np.ones(tr.t_s.size, dtype=bool)
            y = np.zeros(tr.t_s.size)
        elif positive is not None and not positive(f):  # another head's fault: pre-onset only
            keep = tr.t_s < f.onset_s
            y = np.zeros(tr.t_s.size)
        else:
            keep = tr.t_s <= f.onset_s + w_s
            y = (tr.t_s >= f.onset_s).astype(float)
        xs.append(tr.x[keep][:, cols])
        ys.append(y[keep])
    if not xs:
        return np.zeros((0, len(cols))), np.zeros(0)
    return np.vstack(xs), np.concatenate(ys)


def standardise(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per column median ``center`` and standard deviation ``scale`` (NaN ignored; a column
    never available: 0 and 1; a constant one: scale 1) and the standardised rows (NaN -> 0)."""
    with warnings.catch_warnings():  # a feature never available: all NaN (center 0, scale 1)
        warnings.simplefilter("ignore", RuntimeWarning)
        center = np.nanmedian(x, axis=0)
        scale = np.nanstd(x, axis=0)
    center = np.where(np.isnan(center), 0.0, center)
    scale = np.where(~(scale > 1e-9), 1.0, scale)
    return center, scale, np.where(np.isnan(x), 0.0, (x - center) / scale)


def fit_model(
    flights: Sequence[Flight],
    feature_set: str,
    w_s: float,
    kind: str = "logit",
    positive: Callable[[Flight], bool] | None = None,
) -> FaultModel | None:
    """The model (``kind`` ``"logit"`` or ``"trees"``) of one candidate on these flights
    (``None``: no positives). ``positive``: the failure flights whose post-onset samples are
    positives (round 3's heads; the others contribute their pre-onset samples only)."""
    names = FEATURE_SETS[feature_set]
    x, y = _training_rows(flights, names, w_s, positive)
    if y.size == 0 or y.sum() == 0 or y.sum() == y.size:
        return None
    center, scale, z = standardise(x)
    pos = y.sum()
    sw = np.where(y > 0, (y.size - pos) / pos, 1.0)
    if kind == "trees":  # rows thinned (speed; features have a 1-s memory, rows are 20 Hz)
        th = slice(None, None, TREE_ROW_STEP)
        trees, base = fit_trees(z[th], y[th], sample_weight=sw[th])
        return TreeModel(
            tuple(names),
            tuple(float(v) for v in center),
            tuple(float(v) for v in scale),
            trees,
            base,
            label_window_s=w_s,
            feature_set=feature_set,
        )
    w, b = fit_logistic(z, y, lam=LAM, sample_weight=sw)
    return LogitModel(
        tuple(names),
        tuple(float(v) for v in center),
        tuple(float(v) for v in scale),
        tuple(float(v) for v in w),
        b,
        label_window_s=w_s,
        feature_set=feature_set,
    )


def select_rule(rows: Sequence[tuple[float, float, float, float]]) -> int:
    """Index of the chosen candidate; ``rows`` = (recall, precision, F1, mean delay s) each.

    Pre-registered: feasible = precision >= 0.90; among them max recall - 0.02 x delay; if
    none, max F1 - 0.02 x delay. Ties: the later row (callers list larger h, c last).
    """

    def nz(v: float) -> float:
        return 0.0 if math.isnan(v) else v

    feasible = [i for i, r in enumerate(rows) if nz(r[1]) >= MIN_PRECISION]
    pool = feasible or list(range(len(rows)))
    key: Callable[[int], float]
    if feasible:
        key = lambda i: nz(rows[i][0]) - DELAY_PENALTY_PER_S * nz(rows[i][3])  # noqa: E731
    else:
        key = lambda i: nz(rows[i][2]) - DELAY_PENALTY_PER_S * nz(rows[i][3])  # noqa: E731
    best = pool[0]
    for i in pool[1:]:
        if key(i) >= key(best):
            best = i
    return best


def _inner_splits(flights: Sequence[Flight], seed: int) -> list[tuple[list[Flight], list[Flight]]]:
    k = min(INNER_FOLDS, max(2, len(flights)))
    return [(tr, va) for tr, va in fault_folds(flights, k, seed=seed) if tr and va]


KINDS: dict[str, tuple[str, ...]] = {
    "logit": ("logit",),
    "boost": ("logit", "trees"),
    "select": ("logit",),
}
"""Family -> model kinds among the candidates: run 1 ``logit``; run 2 ``boost`` adds D; run 3
``select`` = run 1's candidates plus round 1's CUSUM (:func:`_cusum_row`)."""


def _cusum_row(flights: Sequence[Flight], seed: int) -> tuple[float, float, float, float]:
    """Round 1's CUSUM as one candidate: fitted on each inner training set by its own grid and
    objective, its alarms on the inner validation flights pooled, as (R, P, F1, delay)."""
    pairs: list[tuple[float | None, float | None]] = []
    for tr, va in _inner_splits(flights, seed):
        cfg = fit_from_crossings(tr, [crossing_table(f) for f in tr])
        key = (cfg.warmup_s, cfg.tau_s, cfg.k_z)
        j = CUSUM_H.index(cfg.h_z_s)
        pairs.extend((f.onset_s, _alarm(crossing_table(f)[key], cfg.channels, j)[0]) for f in va)
    sc = score_alarms(pairs)
    return sc.recall, sc.precision, sc.f1, sc.delay_mean_s


def fit_logit_detector(
    flights: Sequence[Flight], *, seed: int = 0, family: str = "logit"
) -> DetectorConfig:
    """Choose and fit the supervised detector on these (training) flights only.

    ``family`` ``"logit"`` (run 1: logistic candidates), ``"boost"`` (run 2: logistic and
    boosted-tree candidates, in that order) or ``"select"`` (run 3: run 1's candidates and
    round 1's CUSUM, ties to the CUSUM; the CUSUM winning returns its settings fitted on all
    ``flights``).
    """
    cands = [(k, fs, w) for k in KINDS[family] for fs in SETS for w in W_GRID]
    alarms: dict[tuple[str, str, float], list[tuple[float | None, Crossed]]]
    alarms = {c: [] for c in cands}
    for tr, va in _inner_splits(flights, seed):
        for kind, fs, w in cands:
            m = fit_model(tr, fs, w, kind)
            for f in va:
                trace = feature_trace(f)
                if m is None or trace.t_s.size == 0:
                    cross: Crossed = {(c, h): None for c in C_GRID for h in H_GRID}
                else:
                    cross = first_crossings(trace.t_s, m.log_odds_rows(trace.x))
                alarms[(kind, fs, w)].append((f.onset_s, cross))
    keys: list[tuple[str, str, float, float, float]] = []
    rows: list[tuple[float, float, float, float]] = []
    for kind, fs, w in cands:
        for c in C_GRID:
            for h in H_GRID:
                sc = score_alarms([(o, cr[(c, h)]) for o, cr in alarms[(kind, fs, w)]])
                keys.append((kind, fs, w, c, h))
                rows.append((sc.recall, sc.precision, sc.f1, sc.delay_mean_s))
    # ties go to the later row: order rows so "later" = larger h, then larger c, then earlier
    # candidate (pre-registered tie order)
    order = sorted(
        range(len(keys)), key=lambda i: (keys[i][4], keys[i][3], -cands.index(keys[i][:3]))
    )
    ordered = [rows[i] for i in order]
    if family == "select":
        best = select_rule(ordered)
        if select_rule([ordered[best], _cusum_row(flights, seed)]) == 1:
            return fit_from_crossings(flights, [crossing_table(f) for f in flights])
    chosen = keys[order[select_rule(ordered)]]
    kind, fs, w, c, h = chosen
    model = fit_model(flights, fs, w, kind)
    if model is None:
        return DetectorConfig()
    model = replace(model, allowance=c, threshold=h)
    cfg = DetectorConfig(channels=BASE_CHANNELS, warmup_s=WARMUP_S, model=model)
    return replace(cfg, hints=_hints(flights, model))


def _hints(flights: Sequence[Flight], model: FaultModel) -> tuple[tuple[str, str], ...]:
    """Per top channel at the training alarms, the fault type it most often announced."""
    votes: dict[str, dict[str, int]] = {}
    for f in flights:
        tr = feature_trace(f)
        if f.onset_s is None or tr.t_s.size == 0:
            continue
        lo = model.log_odds_rows(tr.x)
        alarm = first_crossings(tr.t_s, lo).get((model.allowance, model.threshold))
        if alarm is None or alarm < f.onset_s:
            continue
        i = int(np.searchsorted(tr.t_s, alarm))
        _, terms = model.log_odds(tr.x[min(i, tr.t_s.size - 1)].tolist())
        top = channel_of(model.features[int(np.argmax(terms))])
        votes.setdefault(top, {}).setdefault(f.fault, 0)
        votes[top][f.fault] += 1
    return tuple((c, max(sorted(v), key=lambda k: v[k])) for c, v in sorted(votes.items()))
