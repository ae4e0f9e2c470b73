"""``tools.experiments detection``: the nested evaluation on tiny synthetic flights."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.companion.detect.test_offline import _flight
from tools.experiments.detection import day_folds, detection_results, fault_folds


def test_detection_results_is_json_and_scores_every_test_flight_once_per_seed() -> None:
    fails = [_flight(i, 40.0 + 2 * i) for i in range(6)]
    flights = fails + [_flight(20 + i, None) for i in range(3)]
    res = detection_results(flights, cv="fault", seed=0, folds=3, seeds=2, family="cusum")
    json.dumps(res, allow_nan=False)
    assert len(res["per_flight"]) == 2 * len(flights)
    assert res["protocol"]["seeds"] == [0, 1] and res["protocol"]["folds"] == 3
    assert res["overall"]["recall"] >= 0.75 and res["overall"]["precision"] >= 0.75
    assert res["overall"]["delay_mean_s"] < 2.0
    assert set(res["per_fault"]) == {"engine", "no_failure"}
    assert res["keipour_2019"]["delay_mean_s"] == 2.02
    for row in res["folds"]:  # nested: each fold's settings come from its own training flights
        assert row["n_train"] + row["n_test"] == len(flights)


def test_folds_hold_out_every_flight_once() -> None:
    flights = [_flight(i, 40.0) for i in range(5)] + [_flight(9, None)]
    for splits in (fault_folds(flights, 2, 3), day_folds(flights)):
        held = sorted(f.name for _, te in splits for f in te)
        assert held == sorted(f.name for f in flights)


def test_the_supervised_family_is_nested_too_and_its_configs_round_trip(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from tools.experiments.detection import _cfg_dict, _cfg_from_dict

    monkeypatch.setattr("companion.detect.supervised.SETS", ("A",))
    monkeypatch.setattr("companion.detect.supervised.W_GRID", (10.0,))
    fails = [_flight(i, 40.0 + 2 * i) for i in range(6)]
    flights = fails + [_flight(20 + i, None) for i in range(3)]
    res = detection_results(flights, cv="fault", seed=0, folds=3, seeds=1, family="logit")
    json.dumps(res, allow_nan=False)
    assert res["protocol"]["family"] == "logit" and len(res["per_flight"]) == len(flights)
    cfg = _cfg_from_dict(res["folds"][0]["config"])
    assert cfg.model is not None and _cfg_dict(cfg) == res["folds"][0]["config"]


def test_round3_heads_configs_are_json_and_round_trip() -> None:
    from companion.detect.phase import build_config
    from tests.companion.detect.test_phase import _flight as flight3
    from tools.experiments.detection import _cfg_dict, _cfg_from_dict

    train = [flight3(i, 40.0 + i) for i in range(4)] + [
        flight3(20 + i, 42.0, "rudder") for i in range(3)
    ]
    train += [flight3(40 + i, None) for i in range(3)]
    for nh, params in ((1, ((1.0, 0.5),)), (2, ((1.0, 0.5), (2.0, 1.0)))):
        cfg = build_config(train, nh, "P", True, 4.0, params)
        d = _cfg_dict(cfg)
        json.dumps(d, allow_nan=False)
        back = _cfg_from_dict(json.loads(json.dumps(d)))
        assert back == cfg and _cfg_dict(back) == d


def test_a_given_split_scores_only_its_test_flights_with_the_given_fit() -> None:
    from companion.detect.core import DetectorConfig

    train = [_flight(i, 40.0 + 2 * i) for i in range(4)] + [_flight(20, None)]
    test = [_flight(30, 44.0), _flight(31, None)]
    got: list[int] = []

    def fit(tr: object, seed: int) -> DetectorConfig:
        got.append(len(tr))  # type: ignore[arg-type]
        return DetectorConfig(channels=("aspd_error_m_s",), k_z=2.0, h_z_s=2.0)

    res = detection_results([*train, *test], outer=[(train, test)], fit=fit, choice="given")
    assert got == [5] and res["protocol"]["choice"] == "given"
    assert sorted(r["flight"] for r in res["per_flight"]) == sorted(f.name for f in test)
    assert res["protocol"]["cv"].startswith("given split")


def test_the_command_scores_a_test_folder_with_the_shipped_candidate_refitted(
    tmp_path: Path,
) -> None:
    from tests.tools.test_prediction_experiment import PROCESSED, _subset
    from tools.experiments.__main__ import main

    if not (PROCESSED / "flights.csv").is_file():
        pytest.skip("no ALFA data")
    train = _subset(tmp_path / "train", {"engine": 3, "rudder": 1, "no_failure": 1})
    test = _subset(tmp_path / "test", {"engine": 1, "no_failure": 1}, offset=3)
    out = tmp_path / "o"
    argv = ["detection", "--data", str(train), "--test", str(test), "--no-plots"]
    assert main([*argv, "--frozen", "--out", str(out)]) == 0
    res = json.loads((out / "detection.json").read_text())
    assert res["protocol"]["choice"].startswith("frozen: the shipped candidate")
    assert {r["flight"] for r in res["per_flight"]} == {
        p.name.removesuffix(".csv.gz") for p in test.glob("*/*.csv.gz")
    }
    assert main(["detection", "--data", str(train), "--frozen"]) == 2
    assert main(["detection", "--data", str(train), "--test", str(train)]) == 2
