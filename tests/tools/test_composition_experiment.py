"""``python -m tools.experiments composition`` and ``python -m tools.bench composer``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from companion.core.compose import APPROACHES
from tools._cli import dispatch
from tools.bench.__main__ import SUBCOMMANDS as BENCH
from tools.experiments.__main__ import SUBCOMMANDS as EXPERIMENTS
from tools.experiments.composition import ExperimentConfig, run_experiment, summarise

KEYS = {"successful", "on_time", "mean_delivery_s", "mean_exec_ms", "p99_exec_ms"}


def _exp(argv: list[str]) -> int:
    return dispatch("python -m tools.experiments", "", EXPERIMENTS, argv)


def test_cli_writes_results_csv_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = ["composition", "--requests", "6", "--seed", "3", "--out", str(out), "--workers", "2"]
    assert _exp(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    assert set(doc) == {"requests", "approaches"} and doc["requests"] == 6
    assert list(doc["approaches"]) == list(APPROACHES)
    for figures in doc["approaches"].values():
        assert set(figures) == KEYS
        assert 0 <= figures["on_time"] <= figures["successful"] <= 6
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 * len(APPROACHES)
    for name in ("successful", "on_time", "delivery_time", "execution_time"):
        assert (out / f"{name}.png").stat().st_size > 1000
    extra = json.loads((out / "run.json").read_text())
    assert "optimal_vs_exhaustive" in extra


def test_parallel_run_equals_serial_run() -> None:
    cfg = ExperimentConfig(n_requests=8, seed=5, approaches=("heuristic", "lookahead1", "optimal"))
    serial = run_experiment(cfg, workers=1)
    parallel = run_experiment(cfg, workers=2)

    def strip(rows: list[dict[str, object]]) -> list[dict[str, object]]:
        return [{k: v for k, v in r.items() if k != "exec_ms"} for r in rows]

    assert strip(serial) == strip(parallel)
    s = summarise(serial, cfg)["approaches"]
    p = summarise(parallel, cfg)["approaches"]
    for a in cfg.approaches:
        assert s[a]["successful"] == p[a]["successful"]
        assert s[a]["mean_delivery_s"] == p[a]["mean_delivery_s"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["composition", "--requests", "0"], "--requests"),
        (["composition", "--workers", "0"], "--workers"),
        (["composition", "--approaches", "heuristic,bogus"], "unknown approach"),
        (["composition", "--network", "/nonexistent/net.json"], "not found"),
        (["composition", "--miss-prob", "2"], "miss_prob"),
        (["composition", "--profile", "nope"], "unknown drone profile"),
    ],
)
def test_bad_flags_give_one_line_errors(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _exp([*argv, "--out", str(tmp_path)]) != 0
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_malformed_network_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    assert _exp(["composition", "--network", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not JSON" in err and "\n" not in err


def test_bench_composer_prints_ratios(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "bench.json"
    argv = ["composer", "--requests", "3", "--json", str(js)]
    assert dispatch("python -m tools.bench", "", BENCH, argv) == 0
    out = capsys.readouterr().out
    for a in APPROACHES:
        assert a in out
    doc = json.loads(js.read_text())
    assert doc["approaches"]["exhaustive"]["ratio_to_exhaustive"] == pytest.approx(1.0)
