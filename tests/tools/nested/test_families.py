"""The numpy families: ridge recovers a linear law, the prior is monotone, the shipped prior
Predictor predicts exactly what the prior does and survives save/load."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.predict.predictor import History, Predictor
from tests.tools.nested.helpers import flights
from tools.experiments.nested.candidates import declared, fit_predict
from tools.experiments.nested.families import ElapsedPrior, Ridge
from tools.experiments.nested.ship import build


def test_ridge_recovers_a_linear_relation() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3))
    y = np.stack([x @ [1.0, -2.0, 0.5] + 40.0, x[:, 0] + 5.0], axis=1)
    r = Ridge.fit(x, y, np.zeros((200, 2), dtype=np.int64), alpha=1e-6)
    assert np.allclose(r.coef[:, 0], [1.0, -2.0, 0.5], atol=1e-4)
    assert abs(r.intercept[0] - 40.0) < 1e-3


def test_prior_time_to_failure_never_increases_with_time() -> None:
    h = History.from_flights(flights(12))
    p = ElapsedPrior.fit(h.t_s, h.y, h.kind, bin_s=5.0)
    ttf = p.predict(np.arange(0.0, 300.0, 1.0))[:, 0]
    assert np.all(np.diff(ttf) <= 0) and np.all(ttf >= 0)


def test_shipped_prior_predictor_equals_the_candidate(tmp_path: Path) -> None:
    fl = flights(12)
    train, test = fl[:9], fl[9:]
    want = fit_predict(
        [c for c in declared(gated=False) if c.name == "prior_b5"], train, test, seed=0
    )["prior_b5"]
    model = build("prior_b5", train)
    h = History.from_flights(test)
    assert np.allclose(model.predict_history(h), want)
    model.save(tmp_path / "p.npz", {"selected": "prior_b5"})
    again = Predictor.load(tmp_path / "p.npz")
    assert again.kind == "prior" and np.allclose(again.predict_history(h), want)
    vec = test[0].vectors()
    assert again.predict(vec[:10]).ttf_s == float(want[9, 0])
