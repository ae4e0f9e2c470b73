"""``python -m tools.bench ood`` prints its table (real ALFA + tlogs, no mock flights)."""

from __future__ import annotations

import argparse

import pytest

from companion.paths import data_dir
from tools.bench import ood


def test_bench_ood_prints_every_set(capsys: pytest.CaptureFixture[str]) -> None:
    if not (data_dir() / "alfa" / "processed" / "flights.csv").is_file():
        pytest.skip("ALFA data not available")
    assert ood.run(argparse.Namespace(data=None, drones=0, flights=0)) == 0
    out = capsys.readouterr().out
    for name in ("ALFA held out", "small.tlog", "tlog_data_0.tlog"):
        assert name in out
