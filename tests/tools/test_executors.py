"""Executors: ordered results identical to the serial loop (local processes; Ray if installed)."""

from __future__ import annotations

import importlib.util
import json
import logging
from pathlib import Path

import pytest

from tools._cli import dispatch
from tools.executors import ExecutorError, ExecutorSpec, map_ordered, per_process
from tools.experiments.__main__ import SUBCOMMANDS
from tools.experiments.composition import ExperimentConfig, run_experiment

HAVE_RAY = importlib.util.find_spec("ray") is not None


def _seeded(base: int, item: int) -> tuple[int, float]:
    import random

    return item, random.Random(f"{base}:{item}").random()


def _square_plus(base: int, item: int) -> int:
    return per_process("test", base, lambda b: b * 1000) + item * item


def test_local_processes_return_the_serial_results_in_order() -> None:
    items = list(range(23))
    serial = map_ordered(_seeded, 7, items, ExecutorSpec("local", 1))
    seen: list[int] = []
    local = map_ordered(_seeded, 7, items, ExecutorSpec("local", 2), lambda d, n: seen.append(d))
    assert local == serial and [i for i, _ in local] == items
    assert seen == list(range(1, 24))
    assert map_ordered(_square_plus, 2, [3, 1], ExecutorSpec("local", 2)) == [2009, 2001]


def test_one_summary_line_names_the_items_wall_and_cpu(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="tools.executors"):
        map_ordered(_seeded, 7, [1, 2, 3], ExecutorSpec("local", 2))
    assert "local x2: 3 items" in caplog.text and "s CPU in the items" in caplog.text


def test_bad_specs_are_refused_in_one_line() -> None:
    with pytest.raises(ExecutorError, match="one of local, ray"):
        ExecutorSpec("dask")
    with pytest.raises(ExecutorError, match="HOST:PORT"):
        ExecutorSpec("ray", 2, "nocolon")
    with pytest.raises(ExecutorError, match="needs --executor ray"):
        ExecutorSpec("local", 2, "127.0.0.1:6379")
    with pytest.raises(ExecutorError, match="--workers"):
        ExecutorSpec("local", 0)


def _rows_without_times(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    return [{k: v for k, v in r.items() if k != "exec_ms"} for r in rows]


def test_composition_local_pool_is_identical_to_serial() -> None:
    cfg = ExperimentConfig(n_requests=8, seed=3, approaches=("heuristic", "greedy"))
    serial = run_experiment(cfg, 1)
    pooled = run_experiment(cfg, 2, executor=ExecutorSpec("local", 2))
    assert _rows_without_times(pooled) == _rows_without_times(serial)


def _fleet(out: Path, *extra: str) -> dict[str, object]:
    argv = ["fleet", "--swarms", "3", "--requests", "12", "--arrivals", "poisson:30"]
    argv += ["--seeds", "2", "--out", str(out), *extra]
    assert dispatch("python -m tools.experiments", "", SUBCOMMANDS, argv) == 0
    doc: dict[str, object] = json.loads((out / "results.json").read_text(encoding="utf-8"))
    return doc["policies"]  # type: ignore[return-value]


def test_fleet_cli_local_pool_is_identical_to_serial_and_draws_its_figures(
    tmp_path: Path,
) -> None:
    serial = _fleet(tmp_path / "a", "--workers", "1")
    pooled = _fleet(tmp_path / "b", "--workers", "2")
    assert pooled == serial and set(serial) == {"fcfs", "reserve"}
    for name in ("fleet_outcomes", "pad_wait", "pad_utilisation", "throughput"):
        assert (tmp_path / "b" / f"{name}.png").stat().st_size > 1000
    assert (tmp_path / "b" / "orders.csv").read_text(encoding="utf-8").count("\n") == 1 + 4 * 12


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed (pip install .[distributed])")
def test_ray_is_identical_to_serial(tmp_path: Path) -> None:
    import ray

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        _ray_cases(tmp_path)
    finally:
        ray.shutdown()


def _ray_cases(tmp_path: Path) -> None:
    items = list(range(9))
    spec = ExecutorSpec("ray", 2)
    assert map_ordered(_seeded, 7, items, spec) == map_ordered(_seeded, 7, items)
    cfg = ExperimentConfig(n_requests=6, seed=3, approaches=("heuristic",))
    rows = run_experiment(cfg, 2, executor=spec)
    assert _rows_without_times(rows) == _rows_without_times(run_experiment(cfg, 1))
    ray_doc = _fleet(tmp_path / "r", "--executor", "ray", "--workers", "2")
    assert ray_doc == _fleet(tmp_path / "s", "--workers", "1")
