"""Predictor: loss, schedule, weighting == repetition, determinism, weights, persistence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from companion.features.labels import LABEL_EXACT, LABEL_LOWER, LABEL_UNKNOWN
from companion.features.vectors import IDX, N_FEATURES, FeatureVector, Flight
from companion.predict.model import censored_mae, paper_lr
from companion.predict.predictor import (
    History,
    MeanBaseline,
    Predictor,
    PredictorError,
    concat,
    evaluate,
    load_default_predictor,
)

torch.set_num_threads(1)


def synthetic_flight(seed: int, fault: str = "engine", failing: bool = True) -> Flight:
    """A flight whose speed drops as the failure nears (learnable by a linear model)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(40, 70))
    onset = float(rng.integers(25, n - 5)) if failing else None
    t = np.arange(1.0, n + 1.0)
    x = np.full((n, N_FEATURES), np.nan)
    ttf = np.maximum((onset if onset is not None else n + 30.0) - t, 0.0)
    x[:, IDX["vel_n_m_s"]] = 10.0 + 0.2 * ttf + rng.normal(0, 0.3, n)
    x[:, IDX["alt_error_m"]] = rng.normal(0, 1, n)
    x[:, IDX["ang_vel_x_rad_s"]] = rng.normal(0, 0.1, n)
    return Flight(f"f{seed}", fault, t, x, float(n), onset, f"2018-01-01 00:00:{seed:02d}")


def _hist(seeds: range) -> History:
    return History.from_flights([synthetic_flight(s) for s in seeds])


def test_paper_learning_rate_steps_every_1000_epochs() -> None:
    assert [paper_lr(e) for e in (0, 999, 1000, 1999, 2000, 5000)] == [
        1e-2,
        1e-2,
        1e-3,
        1e-3,
        1e-4,
        1e-4,
    ]


def test_censored_mae_exact_lower_unknown() -> None:
    pred = torch.tensor([[1.0, 0.0], [5.0, 0.0], [1.0, 9.0]], dtype=torch.float64)
    target = torch.tensor([[3.0, 0.0], [4.0, 0.0], [4.0, 1.0]], dtype=torch.float64)
    kind = torch.tensor(
        [[LABEL_EXACT, LABEL_UNKNOWN], [LABEL_LOWER, LABEL_UNKNOWN], [LABEL_LOWER, LABEL_EXACT]]
    )
    w = torch.ones(3, dtype=torch.float64)
    # output 0: |1-3| = 2, above the bound 4 -> 0, below the bound 4 -> 3: mean 5/3
    # output 1: only row 2 exact: |9-1| = 8
    assert float(censored_mae(pred, target, kind, w)) == pytest.approx((5 / 3 + 8) / 2)


def test_new_history_weight_equals_repetition() -> None:
    old, new = _hist(range(3)), _hist(range(10, 12))
    a = Predictor.create("linear", old, seed=3)
    b = a.clone()
    a.train(old, new, 3.0, epochs=60)
    b.train(old, new, 3.0, epochs=60, duplicate=True)
    for wa, wb in zip(a.get_weights(), b.get_weights(), strict=True):
        np.testing.assert_allclose(wa, wb, rtol=1e-9, atol=1e-12)
    with pytest.raises(PredictorError, match="integer"):
        a.train(old, new, 2.5, epochs=1, duplicate=True)
    with pytest.raises(PredictorError, match=">= 0"):
        a.train(old, new, -1.0, epochs=1)


def test_training_is_deterministic_and_learns() -> None:
    train, test = _hist(range(8)), _hist(range(20, 24))
    runs = []
    for _ in range(2):
        p = Predictor.create("linear", train, seed=0)
        res = p.train(train, epochs=300, record_every=50)
        runs.append(p.get_weights())
        assert res.curve[-1][1] < res.curve[0][1]
        assert res.n_samples == train.n
    for wa, wb in zip(*runs, strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert evaluate(p, test)["ttf_mae_s"] < 0.7 * evaluate(MeanBaseline(train), test)["ttf_mae_s"]
    assert p.epochs_trained == 300


def test_weights_roundtrip_and_shape_checks() -> None:
    h = _hist(range(2))
    for kind in ("linear", "mlp"):
        p = Predictor.create(kind, h)
        w = p.get_weights()
        assert all(isinstance(a, np.ndarray) and a.dtype == np.float64 for a in w)
        q = Predictor.create(kind, h, seed=9)
        q.set_weights(w)
        np.testing.assert_array_equal(p.predict_history(h), q.predict_history(h))
        with pytest.raises(PredictorError, match="shape"):
            q.set_weights([np.zeros((1, 1)), *w[1:]])
        with pytest.raises(PredictorError, match="expected"):
            q.set_weights(w[:-1])
        with pytest.raises(PredictorError, match="NaN"):
            q.set_weights([np.full_like(a, np.nan) for a in w])


def test_save_load_roundtrip_and_corrupt_file(tmp_path: Path) -> None:
    h = _hist(range(3))
    p = Predictor.create("mlp", h)
    p.train(h, epochs=20)
    p.save(tmp_path / "m.npz", {"note": "test"})
    q = Predictor.load(tmp_path / "m.npz")
    assert q.kind == "mlp" and q.epochs_trained == 20
    np.testing.assert_array_equal(p.predict_history(h), q.predict_history(h))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(PredictorError, match=r"bad\.npz: not a predictor file"):
        Predictor.load(tmp_path / "bad.npz")
    with pytest.raises(PredictorError, match="not found"):
        load_default_predictor(tmp_path / "missing.npz")


def test_predict_window_and_empty_window() -> None:
    h = _hist(range(3))
    p = Predictor.create("linear", h)
    p.train(h, epochs=50)
    fl = synthetic_flight(30)
    window = fl.vectors()[:20]
    pred = p.predict(window)
    assert pred.ttf_s >= 0 and pred.uptime_s >= 0
    row = p.predict_history(History.from_flight(fl))[19]
    assert pred.ttf_s == pytest.approx(row[0]) and pred.uptime_s == pytest.approx(row[1])
    with pytest.raises(PredictorError, match="at least one"):
        p.predict([])


def test_default_predictor_loads_and_handles_missing_features() -> None:
    p = load_default_predictor()
    blank = FeatureVector(30.0, tuple([float("nan")] * N_FEATURES), 0)
    full = FeatureVector(30.0, tuple([1.0] * N_FEATURES), 10)
    for v in (blank, full):
        out = p.predict([v])
        assert np.isfinite(out.ttf_s) and out.ttf_s >= 0 and np.isfinite(out.uptime_s)


def test_concat_keeps_segments_distinct() -> None:
    a, b = History.from_flight(synthetic_flight(1)), History.from_flight(synthetic_flight(2))
    c = concat([a, History.empty(), b])
    assert c.n == a.n + b.n and np.unique(c.segment).tolist() == [0, 1]


def test_history_from_live_vectors_is_censored_until_known() -> None:
    vecs = synthetic_flight(5).vectors()[:20]  # t = 1..20
    live = History.from_vectors(vecs, now_s=20.0)
    assert (live.kind[:, 0] == LABEL_LOWER).all() and (live.kind[:, 1] == LABEL_UNKNOWN).all()
    assert live.y[0, 0] == 19.0
    failing = History.from_vectors(vecs, now_s=20.0, onset_s=15.0)
    assert (failing.kind[:, 0] == LABEL_EXACT).all() and failing.y[0, 0] == 14.0
    assert (failing.kind[:, 1] == LABEL_LOWER).all() and failing.y[0, 1] == 5.0
    done = History.from_vectors(vecs, now_s=20.0, onset_s=15.0, ended=True)
    assert (done.kind == LABEL_EXACT).all() and done.y[19, 1] == 0.0
