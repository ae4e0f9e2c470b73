"""``python -m tools.experiments prediction`` nested / --ship / --frozen on a few real flights
(tiny configurations: cheap candidates, few epochs)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.paths import data_dir
from tests.tools.test_prediction_experiment import _subset
from tools._cli import dispatch

PROCESSED = data_dir() / "alfa" / "processed"
pytestmark = pytest.mark.skipif(not (PROCESSED / "flights.csv").is_file(), reason="no ALFA data")
SUB = {"prediction": "tools.experiments.prediction"}
TINY = [
    *("--epochs", "20", "--local-epochs", "10", "--node-rounds", "1", "--drones", "2"),
    *("--nodes", "2", "--seeds", "0,1", "--wcfl-seeds", "0", "--lr-epochs", "30"),
    *("--candidates", "prior_b5,prior_b20", "--no-detector", "--no-plots", "--blocks", "none"),
]


def test_nested_ship_then_frozen_scores_exactly_the_shipped_configuration(tmp_path: Path) -> None:
    from companion.features.alfa import load_processed_folder
    from companion.predict.predictor import History, evaluate_predictions
    from tools.experiments.nested.candidates import by_name, fit_predict

    train = _subset(tmp_path / "train", {"engine": 4, "ailerons": 2, "no_failure": 2})
    test = _subset(tmp_path / "test", {"engine": 2, "no_failure": 1}, offset=6)
    ship, out = tmp_path / "p.npz", tmp_path / "nested"
    argv = ["prediction", "--train", str(train), "--cv", "fault", "--folds", "2"]
    rest = ["--no-wcfl", "--ship", str(ship), "--out", str(out)]
    assert dispatch("x", "", SUB, [*argv, *TINY, *rest]) == 0
    r = json.loads((out / "results.json").read_text())
    for key in ("mean_baseline", "linear_regression", "better_model"):
        assert key in r
    assert "per_fault" in r and "nested" in r
    folds = r["nested"]["by_scheme"]["fault"]["per_fold"]
    assert len(folds) == 2 and all(f["selected"] in f["inner_ttf_mae_s"] for f in folds)
    assert len(r["better_model"]["ttf_mae_per_seed"]) == 2
    winner = r["shipped"]["selected"]
    assert ship.is_file() and winner in ship.with_suffix(".md").read_text()

    out2 = tmp_path / "frozen"
    argv = ["prediction", "--train", str(train), "--test", str(test), "--frozen"]
    rest = [*TINY, "--model-file", str(ship), "--out", str(out2)]
    assert dispatch("x", "", SUB, [*argv, *rest]) == 0
    f = json.loads((out2 / "results.json").read_text())
    assert f["mode"] == "frozen" and f["nested"]["frozen_configuration"] == winner
    for key in ("wcfl", "ncfl", "weights", "mean_baseline", "linear_regression", "better_model"):
        assert key in f
    assert f["nested"]["by_scheme"]["frozen"]["per_fold"][0]["selected"] == winner
    # no choice made on the test folder: the shipped configuration trained on --train
    tr, te = load_processed_folder(train), load_processed_folder(test)
    te = sorted(te, key=lambda fl: fl.name)
    want = fit_predict([by_name(winner)], tr, te, seed=0)[winner]
    mae = evaluate_predictions(want, History.from_flights(te))["ttf_mae_s"]
    assert f["better_model"]["ttf_mae_per_seed"][0] == pytest.approx(mae, abs=1e-3)
    assert np.isfinite(f["wcfl"]["ttf_mae_s"]) and f["wcfl_selected"]["per_fold"] == ["w2"]


def test_shipping_is_deterministic(tmp_path: Path) -> None:
    from companion.features.alfa import load_processed_folder
    from tools.experiments.nested.ship import build

    fl = load_processed_folder(_subset(tmp_path / "d", {"engine": 3, "no_failure": 1}))
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    build("prior_b5", fl).save(a, {"selected": "prior_b5"})
    build("prior_b5", fl).save(b, {"selected": "prior_b5"})
    assert a.read_bytes() == b.read_bytes()


def test_bad_input_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from companion.features.alfa import load_processed_folder
    from tools.experiments.nested.ship import build

    train = _subset(tmp_path / "train", {"engine": 2, "no_failure": 1})
    base = ["prediction", "--train", str(train), "--out", str(tmp_path / "o"), *TINY]
    assert dispatch("x", "", SUB, [*base, "--frozen"]) == 2
    assert "--frozen needs --test" in capsys.readouterr().err
    assert dispatch("x", "", SUB, [*base, "--candidates", "nope"]) == 2
    assert "unknown or unavailable candidate(s): nope" in capsys.readouterr().err
    plain = tmp_path / "plain.npz"
    build("prior_b5", load_processed_folder(train)).save(plain)
    argv = [*base, "--frozen", "--test", str(train), "--model-file", str(plain)]
    assert dispatch("x", "", SUB, argv) == 2
    assert "provenance names no selected configuration" in capsys.readouterr().err


def test_results_carry_the_detection_and_calibration_blocks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--blocks`` puts each block's own nested evaluation under its key in results.json (the
    two evaluations are replaced by fakes here: they have their own tests)."""
    import tools.experiments.calibration as calibration
    import tools.experiments.detection as detection

    seen: dict[str, int] = {}

    def fake(name: str) -> Any:
        def run(flights: Any, **kw: Any) -> dict[str, Any]:
            seen[name] = len(flights)
            return {"fake": name, "cv": kw["cv"]}

        return run

    monkeypatch.setattr(detection, "detection_results", fake("detection"))
    monkeypatch.setattr(calibration, "calibration_results", fake("calibration"))
    train = _subset(tmp_path / "train", {"engine": 4, "ailerons": 2, "no_failure": 2})
    out = tmp_path / "o"
    tiny = [t for t in TINY if t not in ("--blocks", "none")]
    argv = ["prediction", "--train", str(train), "--cv", "fault", "--folds", "2", "--no-wcfl"]
    assert dispatch("x", "", SUB, [*argv, *tiny, "--out", str(out)]) == 0
    r = json.loads((out / "results.json").read_text())
    assert r["detection"] == {"fake": "detection", "cv": "fault"}
    assert r["calibration"] == {"fake": "calibration", "cv": "fault"}
    assert seen == {"detection": 8, "calibration": 8}
    assert dispatch("x", "", SUB, [*argv, *tiny, "--blocks", "nope", "--out", str(out)]) == 2


def test_with_a_test_folder_the_blocks_choose_on_train_and_score_the_test_flights(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Split: settings chosen on --train only, --test scored; --frozen: the shipped detector
    candidate and interval method refitted, no choice (fakes record what they are given)."""
    import tools.experiments.calibration as calibration
    import tools.experiments.detection as detection

    seen: dict[str, dict[str, Any]] = {}

    def fake(name: str) -> Any:
        def run(flights: Any, **kw: Any) -> dict[str, Any]:
            seen[name] = kw
            return {"fake": name}

        return run

    monkeypatch.setattr(detection, "detection_results", fake("detection"))
    monkeypatch.setattr(calibration, "calibration_results", fake("calibration"))
    train = _subset(tmp_path / "train", {"engine": 4, "ailerons": 2, "no_failure": 2})
    test = _subset(tmp_path / "test", {"engine": 2, "no_failure": 1}, offset=6)
    tiny = [t for t in TINY if t not in ("--blocks", "none")]
    argv = ["prediction", "--train", str(train), "--test", str(test), "--no-wcfl", *tiny]
    assert dispatch("x", "", SUB, [*argv, "--out", str(tmp_path / "split")]) == 0
    for name in ("detection", "calibration"):
        (tr, te), *rest = seen[name]["outer"]
        assert not rest and (len(tr), len(te)) == (8, 3)
    assert seen["detection"]["fit"] is None
    assert len(seen["calibration"]["methods"]) > 1

    ship = tmp_path / "p.npz"
    nested = ["prediction", "--train", str(train), "--cv", "fault", "--folds", "2", "--no-wcfl"]
    assert (
        dispatch("x", "", SUB, [*nested, *TINY, "--ship", str(ship), "--out", str(tmp_path / "n")])
        == 0
    )
    frozen = [*argv, "--frozen", "--model-file", str(ship), "--out", str(tmp_path / "frozen")]
    assert dispatch("x", "", SUB, frozen) == 0
    assert callable(seen["detection"]["fit"]) and "no choice" in seen["detection"]["choice"]
    assert seen["calibration"]["methods"] == ("group_b3",)
    assert seen["calibration"]["point_name"]
