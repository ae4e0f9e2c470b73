"""``python -m tools.experiments prediction --unnested`` (issue 5's run) and ``python -m
tools.train`` on real flights; the nested default is tested in ``tests/tools/nested``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from companion.paths import data_dir
from tools._cli import dispatch

PROCESSED = data_dir() / "alfa" / "processed"
pytestmark = pytest.mark.skipif(not (PROCESSED / "flights.csv").is_file(), reason="no ALFA data")

SUB = {"prediction": "tools.experiments.prediction"}


def _subset(dest: Path, picks: dict[str, int], offset: int = 0, broken: bool = False) -> Path:
    """A flights folder with a few real flights (symlinks) and a filtered flights.csv."""
    with open(PROCESSED / "flights.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    chosen = []
    for folder, count in picks.items():
        chosen += [r for r in rows if r["folder"] == folder][offset : offset + count]
    for r in chosen:
        (dest / r["folder"]).mkdir(parents=True, exist_ok=True)
        name = f"{r['flight']}.csv.gz"
        (dest / r["folder"] / name).symlink_to(PROCESSED / r["folder"] / name)
    if broken:
        (dest / "engine").mkdir(parents=True, exist_ok=True)
        (dest / "engine" / "broken.csv.gz").write_bytes(b"\x1f\x8b\x08\x00truncated")
        chosen.append({**chosen[0], "flight": "broken", "folder": "engine"})
    with open(dest / "flights.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, header)
        w.writeheader()
        w.writerows(chosen)
    return dest


FAST = [
    *("--epochs", "40", "--local-epochs", "10", "--nodes", "2", "--node-rounds", "1"),
    *("--drones", "2", "--seeds", "0,1", "--blocks", "none"),
]


def test_split_experiment_writes_results_and_figures(tmp_path: Path) -> None:
    train = _subset(tmp_path / "train", {"engine": 4, "rudder": 1, "no_failure": 1}, broken=True)
    # three sorties, in start-time order engine, engine, no_failure: one mission of two legs
    # (the second, an engine failure, is scored) and one of one leg
    test = _subset(tmp_path / "test", {"engine": 2, "no_failure": 1}, offset=5)
    out = tmp_path / "out"
    argv = [
        "prediction",
        "--unnested",
        "--train",
        str(train),
        "--test",
        str(test),
        "--out",
        str(out),
    ]
    rc = dispatch("x", "", SUB, [*argv, *FAST, "--weights", "1,2", "--threads", "1"])
    assert rc == 0
    r = json.loads((out / "results.json").read_text())
    for key in ("wcfl", "ncfl", "weights", "mean_baseline", "better_model", "per_fault"):
        assert key in r
    assert set(r["weights"]) == {"1", "2"} and r["wcfl"]["weight"] == 2.0
    assert r["wcfl"]["curve"][0][0] == 0 and r["wcfl"]["curve"][-1][0] == 50
    assert [e for e, _ in r["ncfl"]["curve"]] == [e for e, _ in r["wcfl"]["curve"]]
    blocks = (r["wcfl"], r["ncfl"], r["continual_w0"], r["wcfl_local"])
    for block in (*blocks, r["mean_baseline"], r["better_model"]):
        assert np.isfinite(block["ttf_mae_s"]) and np.isfinite(block["uptime_mae_s"])
    for block in blocks:  # mean and spread over the two seeds
        assert len(block["ttf_mae_s_per_seed"]) == 2 and block["ttf_mae_std_s"] >= 0
        assert block["ttf_mae_s"] == pytest.approx(np.mean(block["ttf_mae_s_per_seed"]), abs=1e-3)
    # WCFL/NCFL are scored on the held-out legs after node 1 only, the same rows for both
    assert r["config"]["protocol"] == "legs" and r["config"]["model"] == "mlp"
    assert 0 < r["scoring"]["scored_rows"] < r["scoring"]["all_rows"]
    assert r["wcfl"]["n_ttf"] == r["ncfl"]["n_ttf"] < r["mean_baseline"]["n_ttf"]
    assert set(r["per_fault"]["engine"]["weights_ttf_mae_s"]) == {"1", "2"}
    assert r["per_fault"]["no_failure"]["n_rows"] == 0  # censored, reported, not scored
    assert r["data"]["train"]["skipped"][0]["file"].endswith("broken.csv.gz")
    assert r["flights"] == {"train_folder": 6, "held_out": 3}
    assert (out / "loss.png").stat().st_size > 0 and (out / "weights.png").stat().st_size > 0


def test_cross_validation_mode_holds_every_flight_out_once(tmp_path: Path) -> None:
    train = _subset(tmp_path / "all", {"engine": 4, "ailerons": 2})
    out = tmp_path / "cv"
    argv = ["prediction", "--unnested", "--train", str(train), "--folds", "2", "--out", str(out)]
    extra = ["--weights", "2", "--protocol", "within", "--model", "linear", "--no-plots"]
    assert dispatch("x", "", SUB, [*argv, *FAST, *extra]) == 0
    r = json.loads((out / "results.json").read_text())
    assert r["mode"] == "cross-validation" and r["flights"]["held_out"] == 6
    assert r["config"]["protocol"] == "within" and r["config"]["model"] == "linear"
    # 'within': every held-out flight is scored after its node 1
    assert r["scoring"]["scored_rows"] > r["scoring"]["all_rows"] / 2
    assert r["per_fault"]["engine"]["n_flights"] == 4


def test_leave_one_day_out_folds_are_the_flying_days(tmp_path: Path) -> None:
    from companion.features.alfa import load_processed_folder
    from tools.experiments.nested.folds import day_folds

    flights = load_processed_folder(_subset(tmp_path / "all", {"engine": 10}))
    folds = day_folds(flights)
    days = [{f.start_utc[:10] for f in te} for _, te in folds]
    assert all(len(d) == 1 for d in days) and len(folds) == len({f.start_utc[:10] for f in flights})
    for tr, te in folds:
        assert not {f.name for f in tr} & {f.name for f in te}
        assert len(tr) + len(te) == len(flights)


def test_bad_input_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    train = _subset(tmp_path / "train", {"engine": 2})
    (tmp_path / "empty").mkdir()
    argv = ["prediction", "--train", str(train), "--out", str(tmp_path / "o"), *FAST]
    assert dispatch("x", "", SUB, [*argv, "--test", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("flights.csv: not found (a flights folder needs flights.csv)")
    assert dispatch("x", "", SUB, [*argv, "--test", str(train)]) == 2
    assert "is in both --train and --test" in capsys.readouterr().err
    assert dispatch("x", "", SUB, [*argv, "--weights", "0,a"]) == 2
    assert "--weights" in capsys.readouterr().err
    assert dispatch("x", "", SUB, [*argv, "--seeds", "1,1"]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert dispatch("x", "", SUB, [*argv, "--nodes", "1"]) == 2
    assert "--nodes" in capsys.readouterr().err


def test_train_tool_is_deterministic(tmp_path: Path) -> None:
    from companion.predict.predictor import Predictor
    from tools.train import main

    data = _subset(tmp_path / "d", {"engine": 2, "no_failure": 1})
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert main(["--data", str(data), "--out", str(a), "--epochs", "30"]) == 0
    assert main(["--data", str(data), "--out", str(b), "--epochs", "30"]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert Predictor.load(a).kind == "mlp"
    assert main(["--data", str(tmp_path / "nope"), "--out", str(a)]) == 2


def test_make_split_writes_disjoint_folders(tmp_path: Path) -> None:
    from companion.features.alfa import load_processed_folder

    src = _subset(tmp_path / "src", {"engine": 4, "no_failure": 2})
    dest = tmp_path / "split"
    argv = ["prediction", "--train", str(src), "--make-split", str(dest), "--folds", "2"]
    assert dispatch("x", "", SUB, argv) == 0
    tr = {f.name for f in load_processed_folder(dest / "train")}
    te = {f.name for f in load_processed_folder(dest / "test")}
    assert len(tr) == 3 and len(te) == 3 and not tr & te
    assert dispatch("x", "", SUB, argv) == 2  # refuses to overwrite
