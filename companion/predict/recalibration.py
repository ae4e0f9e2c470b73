"""Group-cross-validated probability recalibration of an interval model (pure numpy).

Pooled residual quantiles (:func:`companion.predict.intervals.fit_intervals`) are calibrated
for rows *like the calibration rows*. When the calibration rows come in groups that differ
from one another (flying days: each day tested one fault at its own timing), a new group's
residuals spread wider than the pooled rows of the known groups, and the pooled intervals
under-cover it. :func:`fit_group_recalibrated` measures that: for every calibration group ``g``
it fits the pooled table on the *other* groups and takes each row of ``g``'s PIT value (the
probability level its residual has under that table, :func:`pit_values`). If the table were
right for new groups these PIT values would be uniform; the recalibration map ``p -> p'`` is
their empirical ``p``-quantile (:func:`recalibration_map`), and the returned model stores, at
every grid probability ``p``, the residual quantile at ``p'`` of the table fitted on all groups.

Source: Kuleshov, Fenner, Ermon (2018), "Accurate uncertainties for deep learning using
calibrated regression", ICML (recalibration of a predictive CDF by the empirical distribution of
its PIT values); here the PIT values are out-of-group, the group being the unit a new test
comes in (a day, a fold of flights).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> days = np.repeat(np.arange(5), 200)
>>> shift = np.array([-20.0, -10.0, 0.0, 10.0, 20.0])[days]  # every day has its own offset
>>> pred = np.column_stack([np.full(1000, 50.0), np.full(1000, 20.0)])
>>> truth = pred + np.column_stack([shift + rng.normal(0, 2, 1000), np.zeros(1000)])
>>> flights = np.arange(1000) // 20
>>> m = fit_group_recalibrated(pred, truth, flights, days, bins=(1, 1))
>>> lo, hi = m.interval(np.array([[50.0, 20.0]]), 0.5)
>>> bool(hi[0, 0] - lo[0, 0] > 20.0)  # wider than the pooled 50 % width (about 20 s)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.predict.intervals import (
    DEFAULT_LEVELS,
    GRID,
    IntervalError,
    IntervalModel,
    TargetIntervals,
    fit_intervals,
    weighted_quantiles,
)

FloatArray = npt.NDArray[np.float64]


def pit_values(t: TargetIntervals, pred: FloatArray, truth: FloatArray) -> FloatArray:
    """Probability level of each ``truth`` under ``t`` given ``pred`` (0..1, linear between the
    grid's residual quantiles; ties in the table are broken by a negligible ramp).

    Examples
    --------
    >>> t = TargetIntervals("ttf", (), (tuple(float(g) * 100.0 for g in GRID),), False, (1,), (1,))
    >>> u = pit_values(t, np.array([0.0, 0.0, 10.0]), np.array([25.0, -5.0, 500.0]))
    >>> np.round(u, 6).tolist()
    [0.25, 0.0, 1.0]
    """
    p = np.maximum(np.asarray(pred, dtype=np.float64), 0.0)
    y = np.asarray(truth, dtype=np.float64)
    r = np.log1p(np.maximum(y, 0.0)) - np.log1p(p) if t.log else y - p
    bins = np.searchsorted(np.asarray(t.edges), p, side="right")
    ramp = np.arange(len(GRID)) * 1e-9
    out = np.zeros(p.shape)
    for b, row in enumerate(t.residual_q):
        sel = bins == b
        if sel.any():
            out[sel] = np.interp(r[sel], np.asarray(row) + ramp, np.asarray(GRID))
    return out


def recalibration_map(pits: FloatArray) -> FloatArray:
    """``p'`` at every grid probability ``p``: the empirical ``p``-quantile of ``pits``
    (identity when there are none).

    Examples
    --------
    >>> m = recalibration_map(np.array([0.0, 0.0, 1.0, 1.0]))  # far too narrow: push outwards
    >>> float(m[10]), float(m[50]), float(m[90])
    (0.0, 0.5, 1.0)
    """
    if pits.size == 0:
        return np.asarray(GRID, dtype=np.float64)
    out: FloatArray = np.clip(weighted_quantiles(pits, np.ones(pits.size), GRID), 0.0, 1.0)
    return out


def _remap(t: TargetIntervals, pmap: FloatArray) -> TargetIntervals:
    grid = np.asarray(GRID)
    rows = tuple(tuple(float(v) for v in np.interp(pmap, grid, row)) for row in t.residual_q)
    return replace(t, residual_q=rows)


def fit_group_recalibrated(
    pred: FloatArray,
    truth: FloatArray,
    flights: Sequence[Any] | npt.NDArray[Any],
    calib_groups: Sequence[Any] | npt.NDArray[Any],
    *,
    exact: npt.NDArray[np.bool_] | None = None,
    levels: Sequence[float] = DEFAULT_LEVELS,
    bins: tuple[int, int] = (3, 1),
) -> IntervalModel:
    """:func:`fit_intervals` on all rows, recalibrated by leave-one-group-out PIT values.

    Parameters
    ----------
    pred, truth : array (n, 2)
        Out-of-fold predictions and labels (time to failure, uptime), seconds.
    flights : array (n,)
        Flight of each row (as ``fit_intervals``'s ``groups``).
    calib_groups : array (n,)
        Calibration group of each row (the inner fold it was predicted in: a day, a fold).
    exact, levels, bins
        As :func:`fit_intervals`.

    A group whose complement cannot be fitted (no exact label of a target) contributes no PIT
    value; with fewer than 2 usable groups the map is the identity (the pooled model).
    """
    p = np.asarray(pred, dtype=np.float64)
    y = np.asarray(truth, dtype=np.float64)
    fl = np.asarray(flights)
    grp = np.asarray(calib_groups)
    ok = np.ones(p.shape, dtype=bool) if exact is None else np.asarray(exact, dtype=bool)
    if grp.shape != (p.shape[0],):
        raise IntervalError(f"calib_groups must be (n,), got {grp.shape}")
    base = fit_intervals(p, y, fl, exact=ok, levels=levels, bins=bins)
    pits: list[list[FloatArray]] = [[], []]
    for g in np.unique(grp):
        out = grp != g
        try:
            m = fit_intervals(p[out], y[out], fl[out], exact=ok[out], levels=levels, bins=bins)
        except IntervalError:
            continue
        for j, t in enumerate((m.ttf, m.uptime)):
            sel = (~out) & ok[:, j] & np.isfinite(p[:, j]) & np.isfinite(y[:, j])
            if sel.any():
                pits[j].append(pit_values(t, p[sel, j], y[sel, j]))
    targets = []
    for j, t in enumerate((base.ttf, base.uptime)):
        u = np.concatenate(pits[j]) if len(pits[j]) >= 2 else np.zeros(0)
        targets.append(_remap(t, recalibration_map(u)))
    return replace(
        base,
        ttf=targets[0],
        uptime=targets[1],
        method=f"{base.method}, recalibrated by leave-one-group-out PIT values",
    )
