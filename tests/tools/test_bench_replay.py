"""``python -m tools.bench replay`` runs and prints both throughputs (figures are not asserted)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from companion.paths import data_dir
from tools._cli import ToolError
from tools.bench import replay as bench


def _args(file: Path, vehicles: int = 3) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    return parser.parse_args([str(file), "--repeat", "1", "--vehicles", str(vehicles),
                              "--seconds", "1"])  # fmt: skip


def test_bench_prints_both_throughputs(capsys: pytest.CaptureFixture[str]) -> None:
    path = data_dir() / "tlogs" / "tlog_data_0.tlog"
    if not path.is_file():
        pytest.skip("real tlog not available")
    assert bench.run(_args(path)) == 0
    out = capsys.readouterr().out
    assert "pymavlink mavutil recv_match" in out
    assert "groundlink replay --rate max" in out
    assert "fastest pymavlink baseline" in out
    assert "monitor ingest (parse + reducer), 3 vehicles" in out


def test_bench_missing_file_is_a_tool_error(tmp_path: Path) -> None:
    with pytest.raises(ToolError):
        bench.run(_args(tmp_path / "none.tlog"))
