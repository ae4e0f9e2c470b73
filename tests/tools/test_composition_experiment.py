"""``python -m tools.experiments composition`` and ``python -m tools.bench composer``."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from companion.core.compose import APPROACHES
from tools._cli import dispatch
from tools.bench.__main__ import SUBCOMMANDS as BENCH
from tools.experiments.__main__ import SUBCOMMANDS as EXPERIMENTS
from tools.experiments.composition import ExperimentConfig, run_experiment, summarise

KEYS = {"successful", "on_time", "mean_delivery_s", "mean_exec_ms", "p99_exec_ms"}
NEW_KEYS = {
    "early",
    "late",
    "non_simultaneous",
    "failed",
    "rejected",
    "mean_on_time_delivery_s",
    "mean_delivery_held_s",
    "mean_early_by_s",
    "mean_late_by_s",
}


def _exp(argv: list[str]) -> int:
    return dispatch("python -m tools.experiments", "", EXPERIMENTS, argv)


def test_cli_writes_results_csv_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = ["composition", "--requests", "6", "--seed", "3", "--out", str(out), "--workers", "2"]
    assert _exp(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    assert set(doc) == {"requests", "approaches", "network"} and doc["requests"] == 6
    assert doc["network"] == "default Manhattan 208"
    assert list(doc["approaches"]) == list(APPROACHES)
    for figures in doc["approaches"].values():
        assert set(figures) == KEYS | NEW_KEYS
        assert 0 <= figures["on_time"] <= figures["successful"] <= 6
        parts = ("on_time", "early", "late", "non_simultaneous", "failed", "rejected")
        assert sum(figures[k] for k in parts) == 6
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 * len(APPROACHES)
    assert all(float(r["window_start_s"]) < float(r["window_end_s"]) for r in rows)
    for name in ("successful", "on_time", "delivery_time", "execution_time", "delivery_outcomes"):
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
        (["composition", "--loss-bound-s", "-1"], "--loss-bound-s"),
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


def _rows(**outcomes: tuple[str, float | None]) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for i, (outcome, delivery) in enumerate(outcomes.values()):
        rows.append(
            {
                "request_id": i,
                "approach": "heuristic",
                "success": outcome in ("on_time", "early", "late", "non_simultaneous"),
                "on_time": outcome == "on_time",
                "delivery_s": delivery,
                "exec_ms": 1.0,
                "outcome": outcome,
                "window_start_s": 100.0,
                "window_end_s": 200.0,
            }
        )
    return rows


def test_early_deliveries_are_reported_apart_from_on_time_ones() -> None:
    rows = _rows(
        a=("on_time", 150.0), b=("early", 40.0), c=("late", 260.0), d=("hard_failure", None)
    )
    cfg = ExperimentConfig(n_requests=4, approaches=("heuristic",))
    s = summarise(rows, cfg, "Test city")["approaches"]["heuristic"]
    assert (s["successful"], s["on_time"], s["early"], s["late"], s["failed"]) == (3, 1, 1, 1, 1)
    assert s["mean_delivery_s"] == 150.0  # the paper's mean, early arrival included as it was
    assert s["mean_on_time_delivery_s"] == 150.0
    assert s["mean_delivery_held_s"] == pytest.approx((150.0 + 100.0 + 260.0) / 3, abs=1e-3)
    assert s["mean_early_by_s"] == 60.0 and s["mean_late_by_s"] == 60.0


def test_everything_rejected_draws_no_zero_bars(tmp_path: Path) -> None:
    from companion.core.skyway import dumps_network, make_network

    far = make_network(
        [(0, 60.17, 24.94), (1, 60.35, 24.94), (2, 60.53, 24.94)], [(0, 1), (1, 2)], name="Far"
    )
    f = tmp_path / "far.json"
    f.write_text(dumps_network(far))
    out = tmp_path / "out"
    argv = ["composition", "--requests", "5", "--network", str(f), "--out", str(out)]
    assert _exp([*argv, "--workers", "1", "--approaches", "heuristic,optimal"]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["network"] == "Far"
    for s in doc["approaches"].values():
        assert s["rejected"] == 5 and s["successful"] == 0
        assert s["mean_on_time_delivery_s"] is None and s["mean_delivery_held_s"] is None
    delivery = _figures(doc, tmp_path)["delivery_time.png"]
    assert len(delivery.patches) == 0  # no 0-s bars
    assert "no deliveries" in " ".join(t.get_text() for t in delivery.texts)
    assert "network Far" in delivery.get_title()


def _figures(summary: dict[str, object], out: Path) -> dict[str, Axes]:
    """Axes of each figure ``write_figures`` draws, by file name."""
    from matplotlib import pyplot as plt

    from tools.experiments import composition

    axes: dict[str, Axes] = {}
    real_savefig = Figure.savefig

    def keep(fig: Figure, path: Path, **kw: object) -> None:
        axes[Path(path).name] = fig.axes[0]

    Figure.savefig = keep  # type: ignore[method-assign,assignment]
    try:
        composition.write_figures(summary, out)
    finally:
        Figure.savefig = real_savefig  # type: ignore[method-assign]
    plt.close("all")
    return axes


def test_an_approach_without_deliveries_gets_a_note_not_a_bar(tmp_path: Path) -> None:
    rows = _rows(a=("on_time", 150.0), b=("early", 40.0))
    cfg = ExperimentConfig(n_requests=2, approaches=("heuristic",))
    ok = summarise(rows, cfg, "Test city")["approaches"]["heuristic"]
    none = {**ok, "successful": 0, "on_time": 0, "early": 0, "failed": 2}
    none.update(mean_delivery_s=0.0, mean_on_time_delivery_s=None)
    doc = {"requests": 2, "network": "Test city", "approaches": {"heuristic": ok, "greedy": none}}
    axes = _figures(doc, tmp_path)
    delivery = axes["delivery_time.png"]
    execution = axes["execution_time.png"]
    assert execution.get_yscale() == "log" and 0 < execution.get_ylim()[0] < 1.0
    heights = sorted(round(p.get_height()) for p in delivery.patches if isinstance(p, Rectangle))
    assert heights == [95, 150]  # heuristic's two bars (all, on time); nothing for greedy
    assert "no deliveries" in " ".join(t.get_text() for t in delivery.texts)
    assert "Test city" in delivery.get_title()


def test_risk_sweep_is_identical_for_any_worker_count() -> None:
    cfg = ExperimentConfig(
        n_requests=6,
        seed=5,
        approaches=("baseline", "heuristic", "optimal"),
        noise="calibrated",
        risk=(0.5, 0.1),
    )
    serial = run_experiment(cfg, workers=1)
    parallel = run_experiment(cfg, workers=2)

    def strip(rows: list[dict[str, object]]) -> list[dict[str, object]]:
        return [{k: v for k, v in r.items() if k != "exec_ms"} for r in rows]

    assert strip(serial) == strip(parallel)
    assert len(serial) == 6 * 3 * 2 and {r["risk_q"] for r in serial} == {0.5, 0.1}
    wider = run_experiment(replace(cfg, spread_scale=3.0), workers=1)
    assert len(wider) == len(serial)


def test_cli_risk_sweep_writes_table_and_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = [
        *("composition", "--requests", "4", "--seed", "3", "--out", str(out), "--workers", "1"),
        *("--approaches", "heuristic,lookahead1", "--noise", "calibrated", "--risk", "0.5,0.1"),
    ]
    assert _exp(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["noise"] == "calibrated" and list(doc["risk_sweep"]) == ["0.5", "0.1"]
    for block in doc["risk_sweep"].values():
        for figures in block.values():
            assert sum(figures[k] for k in ("on_time", "early", "late", "failed")) <= 4
    assert doc["approaches"] == doc["risk_sweep"]["0.5"] | {
        a: doc["approaches"][a] for a in doc["approaches"]
    }
    assert (out / "risk_sweep.png").stat().st_size > 1000
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 2 * 2 and {r["risk_q"] for r in rows} == {"0.5", "0.1"}
    assert "risk sweep" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--risk", "0"], "--risk"),
        (["--risk", "0.5,abc"], "--risk"),
        (["--risk", ","], "--risk is empty"),
        (["--noise", "calibrated", "--exact-predictions"], "contradict"),
        (["--risk", "0.1", "--intervals", "/nonexistent/iv.json"], "cannot read"),
        (["--risk", "0.1", "--spread-scale", "-1"], "--spread-scale"),
    ],
)
def test_bad_risk_flags_give_one_line_errors(
    extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _exp(["composition", *extra, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err
