"""Choosing round 5's novelty-count settings on training flights only (docs/detection.md).

:func:`fit_range_detector` ``(flights, *, seed=0) -> DetectorConfig`` pools the validation
flights of the 3 inner fault-stratified folds (nothing is fitted, so that is every training
flight once) and picks, from the pre-registered :func:`grid`, by round 2's rule
(:func:`companion.detect.supervised.select_rule`); ties go to larger ``k``, then larger
``hold_s``, larger ``margin``, larger ``lag_s``, the earlier feature set. Per-flight first
alarms depend on that flight alone (cached per flight).

Examples
--------
>>> len(grid()), grid()[0]
(54, ('C', 0.0, 2.0, 0.0))
>>> K_GRID[-1]
32
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Sequence

from companion.detect.core import DetectorConfig
from companion.detect.features import BASE_CHANNELS, FEATURE_INDEX, FEATURE_SETS, WIDE_CHANNELS
from companion.detect.metrics import score_alarms
from companion.detect.novelty import SPAN_S, RangeModel, first_alarms, range_counts
from companion.detect.supervised import WARMUP_S, _inner_splits, feature_trace, select_rule
from companion.features.vectors import Flight

SETS: tuple[str, ...] = ("C", "P", "Y")
MARGINS: tuple[float, ...] = (0.0, 0.1, 0.25)
LAGS_S: tuple[float, ...] = (2.0, 5.0)
HOLDS_S: tuple[float, ...] = (0.0, 0.5, 1.0)
K_GRID: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32)

Cand = tuple[str, float, float, float]
"""(feature set, margin, lag s, hold s)."""

_ALARMS: weakref.WeakKeyDictionary[Flight, dict[Cand, dict[int, float | None]]] = (
    weakref.WeakKeyDictionary()
)


def grid() -> list[Cand]:
    """The pre-registered (set, margin, lag, hold) candidates (each with every ``k``)."""
    return list(itertools.product(SETS, MARGINS, LAGS_S, HOLDS_S))


def flight_alarms(flight: Flight) -> dict[Cand, dict[int, float | None]]:
    """Per candidate and ``k`` the flight's first alarm (cached; the flight alone decides)."""
    got = _ALARMS.get(flight)
    if got is not None:
        return got
    tr = feature_trace(flight)
    out: dict[Cand, dict[int, float | None]] = {}
    for fs, m, lag in itertools.product(SETS, MARGINS, LAGS_S):
        cols = [FEATURE_INDEX[f] for f in FEATURE_SETS[fs]]
        x = tr.x[:, cols]
        n = range_counts(tr.t_s, x, margin=m, lag_s=lag)
        t_min = tr.t_s[0] + lag + SPAN_S if tr.t_s.size else 0.0
        for hold in HOLDS_S:
            out[(fs, m, lag, hold)] = first_alarms(
                tr.t_s, n, hold_s=hold, ks=K_GRID, t_min_s=float(t_min)
            )
    _ALARMS[flight] = out
    return out


def fit_range_detector(flights: Sequence[Flight], *, seed: int = 0) -> DetectorConfig:
    """Choose the novelty-count settings on these (training) flights only (module doc)."""
    pooled: list[Flight] = [f for _, va in _inner_splits(flights, seed) for f in va]
    keys: list[tuple[Cand, int]] = []
    rows: list[tuple[float, float, float, float]] = []
    cands = grid()
    for cand in cands:
        for k in K_GRID:
            sc = score_alarms([(f.onset_s, flight_alarms(f)[cand][k]) for f in pooled])
            keys.append((cand, k))
            rows.append((sc.recall, sc.precision, sc.f1, sc.delay_mean_s))
    # ties go to the later row: larger k, hold, margin, lag, then the earlier set
    order = sorted(
        range(len(keys)),
        key=lambda i: (
            keys[i][1],
            keys[i][0][3],
            keys[i][0][1],
            keys[i][0][2],
            -SETS.index(keys[i][0][0]),
        ),
    )
    (fs, m, lag, hold), k = keys[order[select_rule([rows[i] for i in order])]]
    return build_range_config(fs, m, lag, hold, k)


def build_range_config(
    fs: str, margin: float, lag_s: float, hold_s: float, k: int
) -> DetectorConfig:
    """The detector of one candidate (``fs`` one of :data:`SETS`)."""
    model = RangeModel(
        FEATURE_SETS[fs], margin=margin, lag_s=lag_s, hold_s=hold_s, k=k, feature_set=fs
    )
    chans = WIDE_CHANNELS if fs == "Y" else BASE_CHANNELS
    return DetectorConfig(channels=chans, warmup_s=WARMUP_S, model=model)
