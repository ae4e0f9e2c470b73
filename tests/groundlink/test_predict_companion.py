"""``--predict`` against the companion's real feature window (and its shipped model, if present)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from groundlink.predict import PredictUnavailableError, WindowPredictor, load_companion_predictor
from groundlink.replay import ReplaySession, run_max


def test_companion_feature_window_drives_predictions(tlog_data_0: Path) -> None:
    pipeline = pytest.importorskip("companion.features.pipeline")
    seen: list[int] = []

    def predict(window: Sequence[Any]) -> tuple[float, float]:
        seen.append(len(window))
        return 30.0, 10.0

    predictor = WindowPredictor(pipeline.FeatureWindow, predict, history_n=10)
    session = ReplaySession(predictor=predictor)
    run_max(session, tlog_data_0.read_bytes())
    preds = session.report()["predictions"]
    assert len(preds) >= 10  # one per second of an 11.5 s flight
    assert all(p["sysid"] == 1 for p in preds)
    assert max(seen) == 10
    times = [p["t_s"] for p in preds]
    assert times == sorted(times)
    assert predictor.errors == 0


def test_shipped_predictor_or_clear_error(tlog_data_0: Path) -> None:
    try:
        predictor = load_companion_predictor()
    except PredictUnavailableError as exc:
        assert "--predict" in str(exc)
        return
    session = ReplaySession(predictor=predictor)
    run_max(session, tlog_data_0.read_bytes())
    preds = session.report()["predictions"]
    assert preds
    assert all(p["ttf_s"] >= 0 and p["uptime_s"] >= 0 for p in preds)
