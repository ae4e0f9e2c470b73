"""``tools.experiments detection-ceiling``: the in-sample bounds on tiny synthetic flights."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from companion.features.vectors import Flight
from tests.companion.detect.test_phase import _flight
from tools.experiments import detection_ceiling as dc


def test_sweep_counts_early_alarms_as_false_positives_and_misses() -> None:
    # flight 1 separable (pre 0.2, window 0.9); flight 2 alarms early at any tau < 0.5;
    # a no-failure flight peaks at 0.3
    got = dc.sweep_threshold([(0.2, 0.9), (0.5, 0.4), (0.3, None)])
    best = got["best_recall_at_precision"]
    assert best == {
        "threshold": 0.5,
        "tp": 1,
        "fp": 0,
        "precision": 1.0,
        "recall": 0.5,
        "f1": pytest.approx(2 / 3),
    }
    assert got["failure_flights"] == 2


def test_sweep_without_a_precise_threshold_says_none() -> None:
    got = dc.sweep_threshold([(0.9, 0.5), (0.8, None)])
    assert got["best_recall_at_precision"] is None


def test_leaves_range_ignores_columns_without_finite_values() -> None:
    pre = np.array([[0.0, np.nan, 1.0], [2.0, np.nan, 1.0]])
    win = np.array([[1.0, 5.0, np.nan], [-0.5, 5.0, np.nan]])
    assert dc.leaves_range(pre, win).tolist() == [True, False, False]


@pytest.fixture(scope="module")
def flights() -> list[Flight]:
    fails = [_flight(i, 40.0 + i) for i in range(4)] + [
        _flight(10 + i, 45.0, "rudder") for i in range(2)
    ]
    return fails + [_flight(20 + i, None) for i in range(3)]


def test_an_engine_step_is_caught_in_sample_by_every_analysis(flights: list[Flight]) -> None:
    inst = dc.instant_ceiling(flights, kinds=("logit",))
    assert inst["logit"]["best_recall_at_precision"]["recall"] > 0.5
    sf = dc.single_feature_oracle(flights)
    assert sf["failure_flights"] == 6 and sf["by_fault"]["engine"]["none_leaves"] == 0
    rc = dc.range_control(flights)
    assert rc["pseudo_onsets"] > 0 and rc["onset_share_any_leaves"] == 1.0


def test_the_command_writes_json_with_every_analysis(
    tmp_path: Path, flights: list[Flight], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        dc,
        "family_ceiling",
        lambda fl: {
            "points": 0,
            "best_recall_at_precision": None,
            "best_f1": None,
            "meeting_goal": [],
            "cloud": [(0.5, 0.5, 3.0)],
        },
    )
    monkeypatch.setattr("companion.features.alfa.load_processed_folder", lambda *a, **k: flights)
    from tools.experiments.__main__ import main

    assert main(["detection-ceiling", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    res = json.loads((tmp_path / "o" / "ceiling.json").read_text())
    assert set(res) >= {"family", "instant", "single_feature", "range_control"}
    assert (tmp_path / "o" / "ceiling.png").stat().st_size > 0
    assert not math.isnan(res["instant"]["trees"]["failure_flights"])


def test_a_bad_horizon_is_a_clear_error(tmp_path: Path) -> None:
    from tools.experiments.__main__ import main

    assert main(["detection-ceiling", "--data", str(tmp_path), "--horizon-s", "0"]) != 0
