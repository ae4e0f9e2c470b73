"""The declared interval methods and the inner selection rule (synthetic residuals)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from tools.experiments.calibration_select import METHODS, fit_method, select_method


def _rows(day_shift_s: float, days: int = 6, seed: int = 0) -> tuple[Any, ...]:
    rng = np.random.default_rng(seed)
    g = np.repeat(np.arange(days), 80)
    pred = np.column_stack([rng.uniform(5, 120, g.size), rng.uniform(10, 30, g.size)])
    off = rng.normal(0, day_shift_s, days)[g]
    truth = pred + np.column_stack([off + rng.normal(0, 4, g.size), rng.normal(0, 2, g.size)])
    return pred, np.maximum(truth, 0.0), np.ones(pred.shape, bool), np.arange(g.size) // 8, g


def test_every_method_fits_and_names_itself() -> None:
    pred, y, ex, fl, g = _rows(5.0)
    for name in METHODS:
        m = fit_method(name, pred, y, ex, fl, g)
        assert m.method.startswith(name)
        assert len(m.ttf.edges) == (2 if name.endswith("b3") else 0)
    with pytest.raises(ValueError, match="unknown interval method"):
        fit_method("magic", pred, y, ex, fl, g)


def test_rule_scores_every_method_on_left_out_groups_and_ties_go_to_the_first() -> None:
    pred, y, ex, fl, g = _rows(0.0)
    c = select_method(pred, y, ex, fl, g)
    assert c.groups == 6 and set(c.loss) == set(METHODS)
    best = min(c.loss.values())
    first_within = next(n for n in METHODS if c.loss[n] <= best + 0.005)
    assert c.winner == first_within


def test_a_single_group_gives_the_first_method() -> None:
    pred, y, ex, fl, _ = _rows(0.0)
    c = select_method(pred, y, ex, fl, np.zeros(pred.shape[0]))
    assert c.winner == METHODS[0] and c.loss == {}
