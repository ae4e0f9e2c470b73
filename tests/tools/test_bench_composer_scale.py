"""``python -m tools.bench composer --sizes``: argument checks and the printed figures."""

from __future__ import annotations

import math

import pytest

from tools._cli import ToolError
from tools.bench.__main__ import main
from tools.bench.composer_scale import loglog_slope, parse_sizes


def test_parse_sizes_rejects_bad_lists() -> None:
    assert parse_sizes("104,208") == [104, 208]
    for bad in ("", "a,b", "1"):
        with pytest.raises(ToolError):
            parse_sizes(bad)


def test_slope_of_a_power_law() -> None:
    assert loglog_slope([10, 100], [3.0, 30.0]) == pytest.approx(1.0)
    assert math.isnan(loglog_slope([10], [3.0]))


def test_bad_sizes_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["composer", "--sizes", "x"]) == 2
    assert "--sizes" in capsys.readouterr().err


def test_sizes_with_a_network_file_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["composer", "--sizes", "104", "--network", "x.json"]) == 2
    assert "--network" in capsys.readouterr().err


def test_negative_loss_bound_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["composer", "--sizes", "104", "--loss-bound-s", "-1"]) == 2
    assert "--loss-bound-s" in capsys.readouterr().err
