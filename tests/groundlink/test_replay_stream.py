"""Replay streams the file in chunks (same report as in memory) and refuses frameless files."""

from __future__ import annotations

import asyncio
import json
import random
from pathlib import Path

import pytest

from groundlink.replay import ReplaySession, replay, run_max
from groundlink.synth import SwarmSpec, swarm_tlog
from groundlink.tlog_file import TlogFile

_FRAMELESS = {
    "readme": b"# groundlink\n\nGround station: monitor, record, replay.\n" * 70,
    "zeros": b"\x00" * 200_000,
    "random": random.Random(7).randbytes(200_000),
    "empty": b"",
}


def test_chunked_file_reports_the_same_as_bytes(small_tlog: Path) -> None:
    whole = ReplaySession()
    run_max(whole, small_tlog.read_bytes())
    chunked = ReplaySession()
    run_max(chunked, TlogFile(small_tlog, chunk_bytes=4093))
    assert chunked.report(source="x") == whole.report(source="x")
    assert chunked.counts.frozen().total == 35912
    assert chunked.counts.window_bytes_max <= 4093 + 8 + 280


def test_paced_chunked_progress_ends_at_the_file_size(tmp_path: Path) -> None:
    path = tmp_path / "s.tlog"
    path.write_bytes(swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=20.0)) + b"\x00" * 5000)
    seen: list[int] = []
    src = TlogFile(path, chunk_bytes=1000)
    asyncio.run(replay(ReplaySession(), src, rate=None, progress=seen.append))
    assert len(seen) >= 2
    assert seen == sorted(seen) and seen[-1] == src.size_bytes


@pytest.mark.parametrize("kind", sorted(_FRAMELESS))
@pytest.mark.parametrize("command", ["replay", "monitor"])
def test_a_file_without_tlog_frames_is_one_line_exit_2(
    kind: str, command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from groundlink.cli import main

    path = tmp_path / f"{kind}.tlog"
    path.write_bytes(_FRAMELESS[kind])
    report = tmp_path / "r.json"
    if command == "replay":
        argv = ["replay", str(path), "--report", str(report), "--no-progress"]
    else:
        argv = ["monitor", "--replay", str(path), "--plain", "--rate", "max"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    size = len(_FRAMELESS[kind])
    assert err[-1].endswith(f"error: {path}: no tlog frames found ({size} bytes scanned)")
    assert len([line for line in err if "error" in line]) == 1
    assert not report.exists()


def test_a_real_tlog_still_exits_0(tlog_data_0: Path, tmp_path: Path) -> None:
    from groundlink.cli import main

    report = tmp_path / "r.json"
    argv = ["replay", str(tlog_data_0), "--report", str(report), "--no-progress"]
    assert main(argv) == 0
    assert json.loads(report.read_text())["messages"]["total"] == 1426
