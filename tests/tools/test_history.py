"""``python -m tools.history``: earlier flights flown offline into the history stores as old
history (deterministic, idempotent, non-IID), and a predictor trained on them predicts the time
to failure of a held-out seeded flight from its precursor."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from companion.app.learning import model_inputs_only, predict_latest
from companion.app.old_history import old_history
from companion.core.energy import PAPER_PROFILE
from companion.features.vectors import FEATURES, FeatureVector
from companion.predict.predictor import DEFAULT_MODEL_PATH, History, Predictor, concat
from companion.store.history import FlightHistory
from sitl_mock.offline import fly, plan_flights
from sitl_mock.seed import seed_folder
from tools.history import main

CONFIG = """
[swarm]
id = 5
key = "0f0e0d0c0b0a09080706050403020100"
history_dir = "history"
telemetry_hz = 2
[request]
source = 0
destination = 2
window_start_s = 30
window_end_s = 400
[[drone]]
id = 1
payload_kg = 0.3
vehicle = "udpin:127.0.0.1:14540"
peer = "127.0.0.1:15540"
[[drone]]
id = 2
payload_kg = 0.6
vehicle = "udpin:127.0.0.1:14541"
peer = "127.0.0.1:15541"
"""
MOCK_MODEL = DEFAULT_MODEL_PATH.parent / "predictor_mock.npz"


def _cfg(tmp_path: Path) -> Path:
    p = tmp_path / "swarm.toml"
    p.write_text(CONFIG)
    return p


def _rows(path: Path) -> list[tuple[object, ...]]:
    with sqlite3.connect(path) as db:
        return db.execute("SELECT flight_id, t_ms, vector FROM features ORDER BY 1, 2").fetchall()


def test_seeding_is_deterministic_idempotent_and_non_iid(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    first = seed_folder(cfg, a, flights=2, duration_s=90.0, jobs=1)
    assert [(r.drone_id, r.flown, r.skipped) for r in first] == [(1, 2, 0), (2, 2, 0)]
    before = _rows(a / "drone1.sqlite")
    again = seed_folder(cfg, a, flights=2, duration_s=90.0, jobs=1)
    assert [(r.flown, r.skipped) for r in again] == [(0, 2), (0, 2)]  # nothing flown again
    assert _rows(a / "drone1.sqlite") == before  # no duplicates, nothing changed
    seed_folder(cfg, b, flights=2, duration_s=90.0, jobs=2)
    assert _rows(b / "drone1.sqlite") == before  # same seed: the same vectors, bit for bit
    with FlightHistory.open(a / "drone1.sqlite", 1) as h:
        assert [f.flight_id for f in h.flights()] == ["earlier-01", "earlier-02"]
        assert len(h.labels("all", kind="soft_failure")) >= 1  # every drone failed once
        h.begin_flight("live", 0.0)  # the live companion's view: all of it is old history
        old = old_history(h, PAPER_PROFILE, 0.3)
    assert old.n > 50 and set(old.segment.tolist()) == {0, 1}
    # non-IID: the drones' earlier flights differ in failures, multipliers and speeds
    p1, p2 = plan_flights(1, 0.3, 6, 11, 240.0), plan_flights(2, 0.6, 6, 11, 240.0)
    assert [f.onset_s is None for f in p1] != [f.onset_s is None for f in p2] or [
        round(f.multiplier, 3) for f in p1
    ] != [round(f.multiplier, 3) for f in p2]


def test_cli_seed_show_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _cfg(tmp_path)
    out = tmp_path / "h"
    args = ["seed", "--config", str(cfg), "--out", str(out), "--flights", "1", "--duration", "60"]
    assert main(args) == 0
    assert "2 flights flown" in capsys.readouterr().out
    assert main(args) == 0
    assert "0 flights flown, 2 already there" in capsys.readouterr().out
    assert main(["show", "--out", str(out)]) == 0
    assert "drone 2: 1 flights" in capsys.readouterr().out
    assert main([*args[:-2], "--duration", "5"]) == 2
    assert "--duration" in capsys.readouterr().err
    assert main(["seed", "--config", str(tmp_path / "nope.toml"), "--out", str(out)]) == 2


def _held_out_flight() -> tuple[list[FeatureVector], float]:
    f = next(x for x in plan_flights(7, 0.5, 20, 424242, 240.0) if (x.onset_s or 0) > 200.0)
    rec = fly(f)
    vecs = [FeatureVector(t, v, 1) for t, v in rec.vectors]
    assert rec.onset_feature_s is not None
    return vecs, rec.onset_feature_s


def _errors(model: Predictor, vecs: list[FeatureVector], onset: float) -> list[float]:
    errs = []
    for i in range(10, len(vecs)):
        p = predict_latest(model, vecs[: i + 1])
        if p is not None and 40.0 <= onset - p.t_s <= 150.0:  # the precursor is visible
            errs.append(abs(p.ttf_s - (onset - p.t_s)))
    return errs


def test_a_model_trained_on_seeded_history_predicts_a_held_out_failure(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    seed_folder(cfg, tmp_path / "train", flights=5, jobs=2)
    parts = []
    for d, payload in ((1, 0.3), (2, 0.6)):
        with FlightHistory.open(tmp_path / "train" / f"drone{d}.sqlite", d) as h:
            h.begin_flight("live", 0.0)
            parts.append(old_history(h, PAPER_PROFILE, payload))
    hist = concat(parts)
    masked = History(model_inputs_only(hist.x), hist.t_s, hist.segment, hist.y, hist.kind)
    model = Predictor.create("mlp", masked, seed=0)
    model.train(masked, epochs=800)
    vecs, onset = _held_out_flight()
    errs = _errors(model, vecs, onset)
    assert len(errs) > 40
    assert float(np.median(errs)) < 30.0
    # the shipped mock-domain model (tools.history train) does at least as well
    shipped = Predictor.load(MOCK_MODEL)
    assert float(np.median(_errors(shipped, vecs, onset))) < 20.0
    # and a healthy flight is never predicted to fail within the demo's horizon (150 s)
    healthy = next(x for x in plan_flights(8, 0.5, 20, 424242, 240.0) if x.onset_s is None)
    hv = [FeatureVector(t, v, 1) for t, v in fly(healthy).vectors]
    preds = [predict_latest(shipped, hv[: i + 1]) for i in range(10, len(hv), 5)]
    assert min(p.ttf_s for p in preds if p is not None) > 150.0
    assert len(FEATURES) == hist.x.shape[1]
