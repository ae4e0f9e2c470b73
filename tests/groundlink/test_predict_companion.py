"""``--predict`` against the companion's real feature window (and its shipped model, if present)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from groundlink.predict import PredictUnavailableError, WindowPredictor, load_companion_predictor
from groundlink.replay import ReplaySession, run_max


def test_companion_feature_window_drives_predictions(tlog_data_0: Path) -> None:
    window = pytest.importorskip("companion.features.window")
    seen: list[int] = []

    def predict(window: Sequence[Any]) -> tuple[float, float]:
        seen.append(len(window))
        return 30.0, 10.0

    predictor = WindowPredictor(window.FeatureWindow, predict, history_n=10)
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


def test_disarmed_ardusub_is_flagged_outside_the_training_domain(
    small_tlog: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """The shipped (ALFA fixed-wing) model on a disarmed ArduSub: every prediction unreliable.

    Its RMS z-score is low (a vehicle at rest sits at the middle of the training marginals), so
    the warning comes from the speed check: the companion never predicts below cruise speed."""
    pytest.importorskip("companion.predict.predictor")
    from companion.mavlink.names import OOD_WARN_Z
    from groundlink.cli import main

    report = tmp_path / "r.json"
    assert main(["replay", str(small_tlog), "--predict", "--report", str(report)]) == 0
    warnings = [
        r.getMessage()
        for r in caplog.records
        if r.levelname == "WARNING" and "system" in r.getMessage()
    ]
    assert len(warnings) == 1
    assert "system 1" in warnings[0] and "not flying" in warnings[0]
    assert f"threshold {OOD_WARN_Z:g} z" in warnings[0] and "unreliable" in warnings[0]
    data = json.loads(report.read_text())
    assert data["prediction_domain"]["1"]["in_domain"] is False
    assert all(p["in_domain"] is False for p in data["predictions"])
    assert all(isinstance(p["ood_z"], float) for p in data["predictions"])


def test_far_telemetry_is_flagged_by_its_distance(tlog_data_0: Path) -> None:
    pytest.importorskip("companion.predict.predictor")
    from companion.mavlink.names import OOD_WARN_Z

    session = ReplaySession(predictor=load_companion_predictor())
    run_max(session, tlog_data_0.read_bytes())
    summary = session.domain_summary()[1]
    assert summary["ood_z_median"] > OOD_WARN_Z  # lin_acc_y 24 standard deviations off
    assert summary["reason"] == "far from the training data"
