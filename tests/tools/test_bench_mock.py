"""``python -m tools.bench mock`` prints its figures (values are not asserted)."""

from __future__ import annotations

import argparse

import pytest

from tools._cli import ToolError
from tools.bench import mock as bench


def _args(*extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    return parser.parse_args(list(extra))


def test_bench_mock_prints_figures(capsys: pytest.CaptureFixture[str]) -> None:
    args = _args("--sizes", "1,2", "--sim-seconds", "2", "--swarm", "2", "--wall-seconds", "0.5",
                 "--repeat", "1")  # fmt: skip
    assert bench.run(args) == 0
    out = capsys.readouterr().out
    assert "simulated steps/s" in out and "MAVLink messages/s" in out
    assert "CPU share" in out and "achieved speed-up" in out


def test_bench_mock_bad_sizes() -> None:
    with pytest.raises(ToolError):
        bench.run(_args("--sizes", "x"))
