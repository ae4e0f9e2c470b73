"""``python -m tools.bench companion``: the figures print, and federated rounds over real
loopback UDP with 30 % loss, duplication and reordering complete with the exact FedAvg of the
updates that arrived."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from tools._cli import ToolError
from tools.bench import companion as bench


def _args(**kw: object) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    ns = p.parse_args([])
    for k, v in kw.items():
        setattr(ns, k, v)
    return ns


def test_bench_prints_latency_and_round_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.run(_args(sim_seconds=30.0, rounds=2, loss="0", skip_demo=True)) == 0
    out = capsys.readouterr().out
    assert "p50" in out and "p99" in out
    assert "2/2 rounds completed" in out and "skipped" in out


async def test_udp_rounds_with_30_percent_loss_give_the_exact_aggregate() -> None:
    r = await bench.round_bench(5, 3, 0.3, seed=7)
    assert r["completed"] == 3 and r["failed"] == 0
    assert r["correct_aggregate"] == 3
    assert r["dropped"] > 0


def test_demo_usage_reads_a_run_folder(tmp_path: Path) -> None:
    rep = {"meta": {"wall_s": 50.0, "speedup": 15},
           "drones": [{"drone": 1, "cpu_s": 4.0, "max_rss_mb": 300.0}]}  # fmt: skip
    (tmp_path / "report.json").write_text(json.dumps(rep))
    u = bench.demo_usage(tmp_path)
    assert u["companions"] == [(1, 4.0, 300.0)]
    with pytest.raises(ToolError):
        bench.demo_usage(tmp_path / "nope")
    with pytest.raises(ToolError):
        bench.run(_args(loss="x"))
