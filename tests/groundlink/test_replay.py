"""Replay: report, plot, pacing, forwarding and the --predict protocol."""

from __future__ import annotations

import asyncio
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")

from groundlink.link import open_link, parse_endpoint
from groundlink.predict import WindowPredictor
from groundlink.replay import ReplaySession, replay, run_max, write_plot, write_report
from groundlink.synth import SwarmSpec, swarm_tlog
from groundlink.tlog import Frame, StreamParser, read_tlog


def test_report_on_real_tlog(tlog_data_0: Path, tmp_path: Path) -> None:
    session = ReplaySession()
    n = run_max(session, tlog_data_0.read_bytes())
    assert n == 1426
    report = session.report(source=str(tlog_data_0), wall_s=0.5)
    assert report["duration_s"] == pytest.approx(11.5, abs=0.1)
    assert report["messages"]["total"] == 1426
    assert len(report["messages"]["by_type"]) == 30
    assert report["messages"]["bad_bytes"] == 0
    sys1 = report["systems"]["1"]
    assert sys1["autopilot"] == "ARDUPILOTMEGA"
    assert sys1["modes_seen"]
    assert sys1["battery"]["min_pct"] <= sys1["battery"]["start_pct"]
    assert report["systems"]["255"]["is_gcs"] is True
    assert "predictions" not in report
    out = tmp_path / "r.json"
    write_report(report, out)
    assert json.loads(out.read_text())["messages"]["total"] == 1426
    png = tmp_path / "r.png"
    write_plot(session, png, title="t")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_small_tlog_report_counts(small_tlog: Path) -> None:
    session = ReplaySession()
    run_max(session, small_tlog.read_bytes())
    report = session.report()
    assert report["messages"]["total"] == 35912
    assert len(report["messages"]["by_type"]) == 46
    assert report["systems"]["1"]["type"] == "SUBMARINE"


def test_paced_replay_follows_log_time(monkeypatch: pytest.MonkeyPatch) -> None:
    data = swarm_tlog(SwarmSpec(n_vehicles=1, duration_s=2.0))
    frames, _ = read_tlog(data)
    span_s = (frames[-1].timestamp_us - frames[0].timestamp_us) / 1e6
    fake = [0.0]
    slept: list[float] = []
    real_sleep = asyncio.sleep

    async def fake_sleep(delay: float) -> None:
        slept.append(delay)
        fake[0] += delay
        await real_sleep(0)

    monkeypatch.setattr(asyncio, "sleep", fake_sleep)
    wall = asyncio.run(replay(ReplaySession(), data, rate=10.0, clock=lambda: fake[0]))
    assert wall == pytest.approx(span_s / 10.0, abs=1e-6)
    assert slept and all(d > 0 for d in slept)


async def test_forward_resends_every_frame() -> None:
    data = swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=1.0))
    frames, _ = read_tlog(data)
    sink = await open_link(parse_endpoint("udpin:127.0.0.1:0"))
    host, port = sink.local_address
    try:
        session = ReplaySession()
        await replay(session, data, rate=None, forward=parse_endpoint(f"udpout:{host}:{port}"))
        parser = StreamParser()
        got: list[Frame] = []
        while len(got) < len(frames):
            chunk = await sink.recv(2.0)
            if chunk is None:
                break
            got.extend(parser.feed(chunk, 0))
        assert [f.raw for f in got] == [f.raw for f in frames]
    finally:
        await sink.close()


class FakeWindow:
    """Emits one vector per whole second of messages (stands in for the companion's window)."""

    def __init__(self) -> None:
        self.origin_s: float | None = None
        self.k = -1

    def add(self, msg: Any, now_s: float) -> list[Any]:
        if self.origin_s is None:
            self.origin_s = now_s
        k = int(now_s - self.origin_s)
        if k > self.k:
            self.k = k
            return [type("V", (), {"t_s": float(k)})()]
        return []

    def flush(self) -> list[Any]:
        return []


def test_predict_protocol_fills_report_and_plot(tmp_path: Path) -> None:
    def predict(window: Sequence[Any]) -> tuple[float, float]:
        return 100.0 - window[-1].t_s, 5.0

    session = ReplaySession(predictor=WindowPredictor(FakeWindow, predict, history_n=3))
    run_max(session, swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=3.0)))
    preds = session.report()["predictions"]
    assert {p["sysid"] for p in preds} == {1, 2}
    assert [p["ttf_s"] for p in preds if p["sysid"] == 1] == [100.0, 99.0, 98.0]
    png = tmp_path / "p.png"
    write_plot(session, png)
    assert png.stat().st_size > 0
