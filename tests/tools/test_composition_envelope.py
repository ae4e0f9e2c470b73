"""``python -m tools.experiments composition --max-speed-kmh / --speeds-kmh`` (issue 17)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tools._cli import dispatch
from tools.experiments.__main__ import SUBCOMMANDS as EXPERIMENTS


def _exp(argv: list[str]) -> int:
    return dispatch("python -m tools.experiments", "", EXPERIMENTS, argv)


def test_a_phantom3_envelope_run_plans_within_it(tmp_path: Path) -> None:
    argv = ["composition", "--requests", "3", "--seed", "3", "--out", str(tmp_path),
            "--profile", "phantom3", "--speeds-kmh", "33.6,36,48,57.6,70", "--max-speed-kmh",
            "57.6", "--approaches", "heuristic,optimal", "--workers", "1"]  # fmt: skip
    assert _exp(argv) == 0
    cfg = json.loads((tmp_path / "run.json").read_text())["config"]
    assert cfg["max_speed_kmh"] == 57.6 and cfg["speeds_kmh"][-1] == 70.0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert set(doc["approaches"]) == {"heuristic", "optimal"}


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--max-speed-kmh", "0"], "--max-speed-kmh"),
        (["--max-speed-kmh", "nan"], "--max-speed-kmh"),
        (["--speeds-kmh", "70,fast"], "--speeds-kmh"),
        (["--speeds-kmh", "70,-5"], "--speeds-kmh"),
        (["--speeds-kmh", ","], "--speeds-kmh"),
    ],
)
def test_bad_envelope_flags_give_one_line_errors(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _exp(["composition", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_envelope_compare_tables_and_plots_runs_over_seeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = []
    for i, ok in enumerate((10, 12)):
        d = tmp_path / f"s{i}"
        d.mkdir()
        figures = {"successful": ok, "on_time": ok - 1, "mean_delivery_s": 100.0 + i}
        (d / "results.json").write_text(json.dumps({"approaches": {"heuristic": figures}}))
        dirs.append(str(d))
    png = tmp_path / "cmp.png"
    assert _exp(["envelope-compare", "--run", f"paper={','.join(dirs)}", "--out", str(png)]) == 0
    out = capsys.readouterr().out
    assert "11.0 [10-12]" in out and "100.5 [100-101]" in out
    assert png.stat().st_size > 1000
    assert _exp(["envelope-compare", "--run", "nolabel"]) == 2
    assert _exp(["envelope-compare", "--run", f"x={tmp_path}/missing"]) == 2
