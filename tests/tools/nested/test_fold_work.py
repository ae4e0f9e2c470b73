"""The nested run spread over executors returns the serial loop's results (issue 16, item 2):
local processes with 1 and 2 workers, and Ray when it is installed (skipped otherwise)."""

from __future__ import annotations

import importlib.util
import json
import uuid
from pathlib import Path
from typing import Any

import pytest

from companion.paths import data_dir
from tests.tools.nested.helpers import flights
from tests.tools.nested.serial_reference import scheme_blocks
from tools._cli import dispatch
from tools.executors import ExecutorSpec
from tools.experiments.nested.fold_work import (
    FoldWork,
    NestedContext,
    run_item,
    scheme_results,
    work_items,
)
from tools.experiments.nested.folds import outer_splits
from tools.experiments.nested.run import RunConfig

HAVE_RAY = importlib.util.find_spec("ray") is not None
PROCESSED = data_dir() / "alfa" / "processed"
CFG = RunConfig(
    seeds=(0, 1),
    wcfl_seeds=(0,),
    outer_k=2,
    candidates=("prior_b5", "ridge_elapsed_a1"),
    drones=2,
    nodes=2,
    pretrain_rounds=2,
    local_epochs=5,
    node_rounds=1,
    weights=(2.0,),
    lr_epochs=20,
)


def _context(cfg: RunConfig = CFG) -> NestedContext:
    fl = flights(12, seed=4)
    schemes = tuple((s, tuple(outer_splits(fl, s, cfg.outer_k))) for s in ("fault", "day"))
    return NestedContext(cfg, schemes, uuid.uuid4().hex)


def _serial(ctx: NestedContext) -> dict[str, Any]:
    """The reference: the fold-after-fold loop, scheme by scheme, in this process."""
    return {
        s: scheme_blocks([], s, ctx.cfg, lambda _m: None, splits=list(f)) for s, f in ctx.schemes
    }


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)  # NaN == NaN here


def test_two_local_workers_return_the_serial_loops_blocks() -> None:
    ctx = _context()
    want = _serial(ctx)
    assert set(want) == {"fault", "day"} and "wcfl" in want["fault"]
    assert len(want["day"]["per_fold"]) == 3
    two = scheme_results(_context(), ExecutorSpec("local", 2))  # fresh flights: cold caches
    assert _same(two, want)


def test_items_are_folds_times_parts_and_unknown_parts_are_refused() -> None:
    ctx = _context(RunConfig(wcfl=False, outer_k=2, candidates=("prior_b5",), lr_epochs=5))
    items = work_items(ctx)
    assert [(w.scheme, w.part) for w in items] == [("fault", "central")] * 2 + [
        ("day", "central")
    ] * 3
    assert run_item(ctx, items[3]).index == 2  # the fold's place in its scheme, from 1
    with pytest.raises(ValueError, match="unknown work part"):
        run_item(ctx, FoldWork("fault", 0, "other"))


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed (pip install .[distributed])")
def test_ray_returns_the_serial_loops_blocks() -> None:
    ctx = _context()
    assert _same(scheme_results(ctx, ExecutorSpec("ray", 2)), _serial(_context()))


def _cli(out: Path, train: Path, *extra: str) -> dict[str, Any]:
    from tests.tools.nested.test_cli import SUB, TINY

    argv = ["prediction", "--train", str(train), "--cv", "both", "--folds", "2"]
    tiny = [*TINY, "--weights", "2"]
    assert dispatch("x", "", SUB, [*argv, *tiny, "--out", str(out), *extra]) == 0
    doc: dict[str, Any] = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert doc.pop("timing")["executor"]["workers"] in (1, 2)
    return doc


@pytest.mark.skipif(not (PROCESSED / "flights.csv").is_file(), reason="no ALFA data")
def test_prediction_cli_results_are_identical_for_1_and_2_workers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.tools.nested.test_cli import SUB, TINY
    from tests.tools.test_prediction_experiment import _subset

    train = _subset(tmp_path / "train", {"engine": 4, "ailerons": 2, "no_failure": 2})
    one = _cli(tmp_path / "one", train, "--workers", "1")
    two = _cli(tmp_path / "two", train, "--workers", "2", "--executor", "local")
    assert one == two and set(one["nested"]["by_scheme"]) == {"fault", "day"}
    base = ["prediction", "--train", str(train), *TINY, "--out", str(tmp_path / "x")]
    assert dispatch("x", "", SUB, [*base, "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    assert dispatch("x", "", SUB, [*base, "--address", "127.0.0.1:6379"]) == 2
    assert "--address needs --executor ray" in capsys.readouterr().err
    if not HAVE_RAY:
        assert dispatch("x", "", SUB, [*base, "--executor", "ray"]) == 2
        assert "needs Ray" in capsys.readouterr().err
