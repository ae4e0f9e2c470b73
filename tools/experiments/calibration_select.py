"""The declared interval methods and the rule that chooses one inside a training set (pure numpy).

Fixed in ``docs/calibration.md`` ("Round 2 ... the rule, fixed before scoring") before any
coverage of the shipped point model was computed. Methods, in declared order (ties to the
earlier): ``pooled_b3`` (round 1: pooled row quantiles, 3 Mondrian TTF bins), ``pooled_b1``
(1 bin), ``group_b3`` / ``group_b1`` (the same, recalibrated by leave-one-group-out PIT values,
:func:`companion.predict.recalibration.fit_group_recalibrated`).

:func:`select_method` scores every method by leave-one-calibration-group-out over the
calibration rows of one training set only: fitted on the other groups (a ``group_*`` method's
recalibration from those groups alone), the left-out group's exact rows scored; loss = mean over
(TTF, uptime) x (50, 80, 90 %) of |pooled coverage - level|.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(1)
>>> days = np.repeat(np.arange(5), 100)
>>> shift = np.array([-30.0, -15.0, 0.0, 15.0, 30.0])[days]
>>> pred = np.column_stack([rng.uniform(10, 90, 500), np.full(500, 20.0)])
>>> truth = pred + np.column_stack([shift + rng.normal(0, 3, 500), rng.normal(0, 3, 500)])
>>> choice = select_method(pred, truth, np.ones((500, 2), bool), np.arange(500) // 10, days)
>>> choice.groups, choice.winner in METHODS, sorted(choice.loss) == sorted(METHODS)
(5, True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.predict.intervals import IntervalError, IntervalModel, fit_intervals
from companion.predict.recalibration import fit_group_recalibrated

FloatArray = npt.NDArray[np.float64]

METHODS: tuple[str, ...] = ("pooled_b3", "pooled_b1", "group_b3", "group_b1")
"""Declared order (ties go to the earlier)."""
RULE_LEVELS: tuple[float, ...] = (0.5, 0.8, 0.9)
TIE_TOL = 0.005


@dataclass(frozen=True)
class MethodChoice:
    """What the rule chose in one training set, and every method's inner loss."""

    winner: str
    loss: dict[str, float]
    groups: int


def fit_method(
    name: str,
    pred: FloatArray,
    truth: FloatArray,
    exact: npt.NDArray[np.bool_],
    flights: npt.NDArray[Any],
    groups: npt.NDArray[Any],
    levels: Sequence[float] = RULE_LEVELS,
) -> IntervalModel:
    """Fit declared method ``name`` on calibration rows (``groups``: calibration group per row)."""
    if name not in METHODS:
        raise ValueError(f"unknown interval method {name!r} (known: {', '.join(METHODS)})")
    bins = (3, 1) if name.endswith("b3") else (1, 1)
    if name.startswith("group"):
        m = fit_group_recalibrated(
            pred, truth, flights, groups, exact=exact, levels=levels, bins=bins
        )
    else:
        m = fit_intervals(pred, truth, flights, exact=exact, levels=levels, bins=bins)
    return IntervalModel(m.ttf, m.uptime, m.levels, f"{name}: {m.method}")


def _inside(m: IntervalModel, pred: FloatArray, truth: FloatArray, level: float) -> FloatArray:
    lo, hi = m.interval(pred, level)
    out: FloatArray = ((truth >= lo) & (truth <= hi)).astype(np.float64)
    return out


def select_method(
    pred: FloatArray,
    truth: FloatArray,
    exact: npt.NDArray[np.bool_],
    flights: npt.NDArray[Any],
    groups: npt.NDArray[Any],
    methods: Sequence[str] = METHODS,
) -> MethodChoice:
    """The declared rule (module docstring) on one training set's calibration rows."""
    hits = {m: np.zeros((2, len(RULE_LEVELS))) for m in methods}
    counts = np.zeros(2)
    used = 0
    for g in np.unique(groups):
        out = groups != g
        fitted: dict[str, IntervalModel] = {}
        try:
            for name in methods:
                fitted[name] = fit_method(
                    name, pred[out], truth[out], exact[out], flights[out], groups[out]
                )
        except IntervalError:
            continue
        used += 1
        for j in range(2):
            sel = (~out) & exact[:, j]
            counts[j] += sel.sum()
            for name, m in fitted.items():
                for i, lv in enumerate(RULE_LEVELS):
                    hits[name][j, i] += _inside(m, pred[sel], truth[sel], lv)[:, j].sum()
    if used == 0 or (counts == 0).any():
        return MethodChoice(methods[0], {}, used)
    target = np.asarray(RULE_LEVELS)
    loss = {
        n: float(np.mean(np.abs(h / counts[:, None] - target[None, :]))) for n, h in hits.items()
    }
    best = min(loss.values())
    winner = next(n for n in methods if loss[n] <= best + TIE_TOL)
    return MethodChoice(winner, {k: round(v, 5) for k, v in loss.items()}, used)
