"""``python -m tools.experiments calibration``: nested coverage on real ALFA flights (tiny runs)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from companion.features.alfa import load_processed_folder
from companion.features.vectors import Flight
from companion.predict.intervals import load_intervals
from companion.predict.predictor import History, MeanBaseline
from tests.tools.test_prediction_experiment import PROCESSED, _subset
from tools._cli import dispatch
from tools.experiments.calibration import Predict, calibration_results, splits
from tools.experiments.calibration_select import METHODS

pytestmark = pytest.mark.skipif(not (PROCESSED / "flights.csv").is_file(), reason="no ALFA data")
SUB = {"calibration": "tools.experiments.calibration"}


def _flights(tmp_path: Path) -> list[Flight]:
    folder = _subset(tmp_path / "d", {"engine": 5, "ailerons": 3, "no_failure": 2})
    return load_processed_folder(folder)


def test_calibration_never_sees_the_outer_test_flights(tmp_path: Path) -> None:
    flights = _flights(tmp_path)
    trained_on: list[set[str]] = []

    def fit(train: Sequence[Flight], seed: int) -> Predict:
        trained_on.append({f.name for f in train})
        mb = MeanBaseline(History.from_flights(train))
        return lambda fl: mb.predict_history(History.from_flights(fl))

    res = calibration_results(flights, cv="fault", seed=0, point_model=fit)
    outer = splits(flights, "fault", 0)
    at = 0
    for tr, te in outer:
        calls = len(splits(tr, "fault", 0)) + 1  # the inner models, then the final one
        names = {f.name for f in te}
        for seen in trained_on[at : at + calls]:
            assert not seen & names  # inner models and the final model: training flights only
        assert trained_on[at + calls - 1] == {f.name for f in tr}
        at += calls
    assert at == len(trained_on)
    cov = res["coverage"]
    assert res["test_flights"] == len(flights)
    for lv in ("50", "80", "90"):
        c = cov["ttf"][lv]
        assert 0.0 <= c["coverage"] <= 1.0 and len(c["per_fold"]) == len(outer)
        assert set(c["per_fault"]) >= {"engine", "ailerons"}
    assert cov["ttf"]["censored"]["n_rows"] > 0
    assert cov["ttf"]["80"]["mean_width_s"] > cov["ttf"]["50"]["mean_width_s"]
    json.dumps(res)  # JSON-able


def test_cli_writes_results_plot_and_a_fitted_model(tmp_path: Path) -> None:
    folder = _subset(tmp_path / "d", {"engine": 5, "ailerons": 3, "no_failure": 2})
    out, fitted = tmp_path / "out", tmp_path / "iv.json"
    argv = ["calibration", "--data", str(folder), "--cv", "fault,day"]
    rc = dispatch(
        "x", "", SUB, [*argv, "--seeds", "0,1", "--out", str(out), "--fit-out", str(fitted)]
    )
    assert rc == 0
    doc = json.loads((out / "results.json").read_text())
    assert len(doc["fault"]["per_seed"]) == 2
    assert "coverage_std_over_seeds" in doc["fault"]["over_seeds"]["ttf_80"]
    assert doc["point_model"] == "prior_b5" and len(doc["day"]["per_seed"]) == 2
    run0 = doc["fault"]["per_seed"][0]
    assert run0["point_model"] == "prior_b5"
    assert all(c["winner"] in METHODS for c in run0["fold_methods"])
    assert (out / "reliability.png").stat().st_size > 1000
    m = load_intervals(fitted)
    assert np.all(m.interval(np.array([40.0, 10.0]), 0.9)[1] >= 0.0)
    prov = json.loads(fitted.read_text())["provenance"]
    assert prov["point_model"] == "prior_b5" and prov["method"] in METHODS


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--cv", "week"], "--cv"),
        (["--seeds", "a"], "--seeds"),
        (["--methods", "magic"], "--methods"),
        (["--point", "magic"], "magic"),
    ],
)
def test_bad_flags_exit_2_with_one_line(
    extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["calibration", "--data", str(PROCESSED), "--out", str(tmp_path), *extra]
    assert dispatch("x", "", SUB, argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err


def test_prediction_ship_writes_the_same_models_intervals(tmp_path: Path) -> None:
    from tests.tools.nested.test_cli import TINY
    from tools.experiments.calibration import intervals_path_for, ship_intervals
    from tools.experiments.nested.ship import read_provenance

    train = _subset(tmp_path / "train", {"engine": 4, "ailerons": 2, "no_failure": 2})
    ship, out = tmp_path / "predictor_default.npz", tmp_path / "nested"
    argv = ["prediction", "--train", str(train), "--cv", "fault", "--folds", "2", "--no-wcfl"]
    sub = {"prediction": "tools.experiments.prediction"}
    assert dispatch("x", "", sub, [*argv, *TINY, "--ship", str(ship), "--out", str(out)]) == 0
    ipath = intervals_path_for(ship)
    assert ipath == tmp_path / "intervals_default.json" and ipath.is_file()
    shipped = json.loads((out / "results.json").read_text())["shipped"]
    winner = read_provenance(ship)["selected"]
    doc = json.loads(ipath.read_text())
    assert doc["provenance"]["point_model"] == winner == shipped["intervals"]["point_model"]
    assert doc["provenance"]["predictor_sha256_16"] == shipped["sha256_16"]
    again = tmp_path / "again.json"
    ship_intervals(again, load_processed_folder(train), candidate=winner)
    redo = json.loads(again.read_text())
    assert redo["ttf"] == doc["ttf"] and redo["uptime"] == doc["uptime"]  # one model, one fit
    assert intervals_path_for(tmp_path / "m.npz") == tmp_path / "m.intervals.json"
