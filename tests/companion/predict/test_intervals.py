"""Calibrated intervals: coverage on fresh draws, Mondrian bins, censored rows, serialisation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from companion.features.vectors import N_FEATURES
from companion.predict.intervals import (
    DEFAULT_INTERVALS_PATH,
    IntervalError,
    IntervalModel,
    fit_intervals,
    load_intervals,
    weighted_quantiles,
)
from companion.predict.predictor import History, Predictor, PredictorError


def _data(n_flights: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heteroscedastic toy errors: TTF noise grows with the prediction, uptime multiplicative."""
    rng = np.random.default_rng(seed)
    rows = 30
    pred_t = rng.uniform(0, 120, n_flights * rows)
    pred_u = rng.uniform(10, 40, n_flights * rows)
    truth_t = pred_t + rng.normal(0, 2 + 0.3 * pred_t)
    truth_u = pred_u * np.exp(rng.normal(0, 0.3, pred_u.size))
    groups = np.repeat(np.arange(n_flights), rows)
    return np.column_stack([pred_t, pred_u]), np.column_stack([truth_t, truth_u]), groups


def _coverage(m: IntervalModel, pred: np.ndarray, truth: np.ndarray, level: float) -> np.ndarray:
    lo, hi = m.interval(pred, level)
    inside: np.ndarray = ((truth >= lo) & (truth <= hi)).mean(axis=0)
    return inside


def test_intervals_cover_fresh_draws_at_their_level() -> None:
    pred, truth, groups = _data(60, seed=1)
    m = fit_intervals(pred, truth, groups)
    p2, t2, _ = _data(60, seed=2)
    t2[:, 0] = np.maximum(t2[:, 0], 0.0)  # labels are >= 0; the intervals are clipped at 0
    for level in (0.5, 0.8, 0.9):
        cov = _coverage(m, p2, t2, level)
        assert np.all(np.abs(cov - level) < 0.04), (level, cov)


def test_mondrian_bins_give_narrow_intervals_to_short_predictions() -> None:
    pred, truth, groups = _data(60, seed=3)
    m = fit_intervals(pred, truth, groups)
    assert len(m.ttf.edges) == 2 and len(m.uptime.edges) == 0 and m.uptime.log
    lo, hi = m.interval(np.array([[5.0, 20.0], [110.0, 20.0]]), 0.8)
    widths = hi[:, 0] - lo[:, 0]
    assert widths[0] < widths[1] / 2
    # the quantile function is monotone in q and clipped at 0 s
    qs = [m.ttf_quantile_s(3.0, q) for q in (0.0, 0.1, 0.5, 0.9, 1.0)]
    assert qs == sorted(qs) and qs[0] == 0.0


def test_censored_rows_are_left_out_of_the_fit() -> None:
    pred, truth, groups = _data(20, seed=4)
    exact = np.ones(pred.shape, dtype=bool)
    exact[:100, 0] = False
    truth[:100, 0] = 1e6  # a lower bound, nonsense as an exact value
    m = fit_intervals(pred, truth, groups, exact=exact)
    assert sum(m.ttf.n_rows) == pred.shape[0] - 100 and sum(m.uptime.n_rows) == pred.shape[0]
    assert m.ttf_quantile_s(50.0, 0.99) < 1000.0
    with pytest.raises(IntervalError, match="no exact ttf"):
        fit_intervals(pred, truth, groups, exact=np.zeros(pred.shape, dtype=bool))


def test_flight_weighting_counts_each_flight_once() -> None:
    r = np.array([0.0] * 9 + [10.0])
    assert weighted_quantiles(r, np.ones(10), [0.8])[0] < 1.0
    g = np.array([0] * 9 + [1])
    pred = np.column_stack([np.zeros(10), np.ones(10)])
    truth = np.column_stack([r, np.ones(10)])
    m = fit_intervals(pred, truth, g, bins=(1, 1), weighting="flight")
    assert m.ttf_quantile_s(0.0, 0.8) > 5.0


def test_pessimistic_multiplier_is_higher_at_low_q() -> None:
    pred, truth, groups = _data(40, seed=5)
    m = fit_intervals(pred, truth, groups)
    assert m.multiplier_quantile(1.5, 0.1) > m.multiplier_quantile(1.5, 0.5)
    assert m.multiplier_quantile(1.5, 0.9) < m.multiplier_quantile(1.5, 0.5)
    assert m.multiplier_quantile(1.0, 0.99) >= 1.0


def test_round_trip_and_bad_input(tmp_path: Path) -> None:
    pred, truth, groups = _data(20, seed=6)
    m = fit_intervals(pred, truth, groups)
    again = IntervalModel.from_dict(json.loads(json.dumps(m.to_dict())))
    assert np.allclose(again.interval(pred[:5], 0.8)[1], m.interval(pred[:5], 0.8)[1], atol=1e-5)
    bad = m.to_dict()
    bad["ttf"]["residual_q"] = bad["ttf"]["residual_q"][:1]
    with pytest.raises(IntervalError, match="shape"):
        IntervalModel.from_dict(bad)
    with pytest.raises(IntervalError):
        IntervalModel.from_dict({"format": 99})
    with pytest.raises(IntervalError, match="level"):
        m.interval(pred, 1.0)
    with pytest.raises(IntervalError, match=r"\(n, 2\)"):
        fit_intervals(pred[:, 0], truth, groups)
    f = tmp_path / "iv.json"
    f.write_text("{ nope")
    with pytest.raises(IntervalError, match="not JSON") as exc:
        load_intervals(f)
    assert str(f) in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(IntervalError, match="cannot read"):
        load_intervals(tmp_path / "missing.json")


def test_shipped_intervals_load() -> None:
    m = load_intervals()
    assert DEFAULT_INTERVALS_PATH.is_file()
    lo, hi = m.interval(np.array([30.0, 20.0]), 0.8)
    assert lo[0] <= 30.0 <= hi[0] and lo[1] <= hi[1]


def _tiny_predictor() -> Predictor:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, N_FEATURES))
    h = History(
        x,
        np.arange(20.0),
        np.zeros(20, dtype=np.int64),
        np.column_stack([np.linspace(50, 0, 20), np.full(20, 10.0)]),
        np.zeros((20, 2), dtype=np.int64),
    )
    return Predictor.create("linear", h, seed=0)


def test_predictor_files_carry_intervals_and_old_files_load_without(tmp_path: Path) -> None:
    p = _tiny_predictor()
    plain = tmp_path / "plain.npz"
    p.save(plain)
    assert Predictor.load(plain).intervals is None
    pred, truth, groups = _data(10, seed=7)
    m = fit_intervals(pred, truth, groups)
    with_iv = tmp_path / "iv.npz"
    p.save(with_iv, {"note": "x"}, intervals=m)
    loaded = Predictor.load(with_iv)
    assert loaded.intervals is not None and loaded.intervals.to_dict() == m.to_dict()
    assert loaded.clone().intervals is loaded.intervals
    # a file saved without intervals is byte-identical to what save wrote before
    again = tmp_path / "again.npz"
    Predictor.load(plain).save(again)
    assert again.read_bytes() == plain.read_bytes()


def test_corrupt_intervals_in_a_model_file_are_one_line(tmp_path: Path) -> None:
    p = _tiny_predictor()
    pred, truth, groups = _data(10, seed=8)
    p.intervals = fit_intervals(pred, truth, groups)
    f = tmp_path / "m.npz"
    p.save(f)
    with np.load(f) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(bytes(arrays["header"].astype(np.uint8)).decode())
    header["intervals"]["ttf"]["edges"] = []
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    with open(f, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(PredictorError, match="corrupt intervals") as exc:
        Predictor.load(f)
    assert "\n" not in str(exc.value)
