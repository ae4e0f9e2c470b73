"""Group-cross-validated recalibration of interval models (pure numpy)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from companion.predict.intervals import GRID, IntervalError, IntervalModel, fit_intervals
from companion.predict.recalibration import (
    fit_group_recalibrated,
    pit_values,
    recalibration_map,
)


def _grouped(shift_s: float, n_groups: int = 8, rows: int = 60, seed: int = 0) -> tuple[Any, ...]:
    rng = np.random.default_rng(seed)
    g = np.repeat(np.arange(n_groups), rows)
    offsets = rng.normal(0.0, shift_s, n_groups)[g]
    pred = np.column_stack([rng.uniform(20, 80, g.size), np.full(g.size, 30.0)])
    noise = np.column_stack([rng.normal(0, 3, g.size), rng.normal(0, 0.1, g.size)])
    truth = pred + np.column_stack([offsets, np.zeros(g.size)]) + noise
    return pred, truth, np.arange(g.size) // 10, g


def _width(m: IntervalModel, level: float) -> float:
    lo, hi = m.interval(np.array([[50.0, 30.0]]), level)
    return float(hi[0, 0] - lo[0, 0])


def test_pit_values_are_uniform_for_the_model_they_were_fitted_by() -> None:
    pred, truth, fl, _ = _grouped(0.0)
    m = fit_intervals(pred, truth, fl, bins=(1, 1))
    u = pit_values(m.ttf, pred[:, 0], truth[:, 0])
    assert np.all((u >= 0) & (u <= 1))
    assert np.quantile(u, [0.1, 0.5, 0.9]) == pytest.approx([0.1, 0.5, 0.9], abs=0.02)


def test_map_is_monotone_and_identity_without_pits() -> None:
    assert recalibration_map(np.zeros(0)).tolist() == list(GRID)
    m = recalibration_map(np.random.default_rng(3).beta(0.5, 0.5, 500))
    assert np.all(np.diff(m) >= 0) and m[0] >= 0 and m[-1] <= 1


def test_group_shifts_widen_the_intervals_and_exchangeable_rows_barely_change_them() -> None:
    pred, truth, fl, g = _grouped(15.0)
    pooled = fit_intervals(pred, truth, fl, bins=(1, 1))
    recal = fit_group_recalibrated(pred, truth, fl, g, bins=(1, 1))
    assert _width(recal, 0.8) >= _width(pooled, 0.8)
    assert "recalibrated" in recal.method
    pred0, truth0, fl0, g0 = _grouped(0.0)
    p0 = fit_intervals(pred0, truth0, fl0, bins=(1, 1))
    r0 = fit_group_recalibrated(pred0, truth0, fl0, g0, bins=(1, 1))
    assert _width(r0, 0.8) == pytest.approx(_width(p0, 0.8), rel=0.15)


def test_one_group_falls_back_to_the_pooled_model_and_bad_groups_raise() -> None:
    pred, truth, fl, _ = _grouped(5.0)
    one = np.zeros(pred.shape[0])
    r = fit_group_recalibrated(pred, truth, fl, one, bins=(1, 1))
    assert r.ttf.residual_q == fit_intervals(pred, truth, fl, bins=(1, 1)).ttf.residual_q
    with pytest.raises(IntervalError, match="calib_groups"):
        fit_group_recalibrated(pred, truth, fl, one[:3])
