"""Replay: report, plot, pacing, forwarding and the --predict protocol."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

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


# --- pacing defaults and --rate -------------------------------------------------------------


def _capture_rate(monkeypatch: pytest.MonkeyPatch) -> list[float | None]:
    """Replace the asyncio replay with one that records its rate and plays at max."""
    import groundlink.replay as replay_mod

    rates: list[float | None] = []
    real = replay_mod.replay

    async def fake(session: ReplaySession, data: bytes, **kw: Any) -> float:
        rates.append(kw["rate"])
        kw.update(rate=None, forward=None)
        return await real(session, data, **kw)

    monkeypatch.setattr(replay_mod, "replay", fake)
    return rates


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ([], None),  # only --report: as fast as possible
        (["--forward", "udpout:127.0.0.1:9"], 1.0),  # someone listens: real time
        (["--show", "--plain"], 1.0),  # someone watches: real time
        (["--forward", "udpout:127.0.0.1:9", "--rate", "max"], None),
        (["--rate", "2.5"], 2.5),
    ],
)
def test_cli_default_rate_is_max_unless_forwarded_or_shown(
    tlog_data_0: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str],
    expected: float | None,
) -> None:
    from groundlink.cli import main

    rates = _capture_rate(monkeypatch)
    argv = ["replay", str(tlog_data_0), "--report", str(tmp_path / "r.json"), *extra]
    assert main(argv) == 0
    assert rates == [expected]


@pytest.mark.parametrize("rate", ["0", "-1", "abc", "nan", "inf", ""])
def test_cli_bad_rate_is_one_line_exit_2(
    tlog_data_0: Path, rate: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from groundlink.cli import main

    assert main(["replay", str(tlog_data_0), "--rate", rate, "--report", "/dev/null"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error: --rate must be max or a positive number" in err[0]


def test_progress_reports_bytes_up_to_the_file_size() -> None:
    data = swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=20.0))
    seen: list[int] = []
    asyncio.run(replay(ReplaySession(), data, rate=None, progress=seen.append))
    assert len(seen) >= 2
    assert seen == sorted(seen) and seen[-1] == len(data)


def test_cli_progress_goes_to_stderr_with_total(
    tlog_data_0: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from groundlink.cli import main

    assert main(["replay", str(tlog_data_0), "--report", str(tmp_path / "r.json")]) == 0
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "replay tlog_data_0.tlog: 64.1 kB/64.1 kB (100%)" in cap.err
    assert main(["replay", str(tlog_data_0), "--report", str(tmp_path / "r.json"),
                 "--no-progress"]) == 0  # fmt: skip
    assert "(100%)" not in capsys.readouterr().err


# --- one battery series for the report and the plot -------------------------------------------


def test_report_battery_comes_from_the_plotted_series(small_tlog: Path) -> None:
    session = ReplaySession()
    run_max(session, small_tlog.read_bytes())
    bat = session.report()["systems"]["1"]["battery"]
    volts = [b.battery_v for b in session.battery if b.sysid == 1 and b.battery_v is not None]
    # every SYS_STATUS / BATTERY_STATUS reading: the 15.488 V dip at 215 s is in the series
    assert bat["min_v"] == min(volts) == pytest.approx(15.488)
    assert bat["start_v"] == volts[0] and bat["end_v"] == volts[-1]
    assert bat["min_pct"] is None  # ArduSub sends battery_remaining = -1
    assert session.state().systems[0].battery_min_v == bat["min_v"]  # the reducer agrees


def test_plot_title_names_the_file_and_vehicle(tlog_data_0: Path) -> None:
    from groundlink.replay import plot_title

    session = ReplaySession()
    run_max(session, tlog_data_0.read_bytes())
    title = plot_title(session, "tlog_data_0.tlog")
    assert title.startswith("tlog_data_0.tlog: sys 1 ") and "s of log" in title


def test_plot_without_battery_or_speed_says_so(tmp_path: Path) -> None:
    session = ReplaySession()
    session.finish()
    png = tmp_path / "empty.png"
    write_plot(session, png, title="empty.tlog")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- out-of-distribution predictions ----------------------------------------------------------


def test_out_of_domain_predictions_are_reported_and_warned(tmp_path: Path) -> None:
    from groundlink.predict import Domain

    def predict(window: Sequence[Any]) -> tuple[float, float]:
        return 10.0, 5.0

    def distance(window: Sequence[Any]) -> float:  # system 2's telemetry is far from training
        return 1.0 if window[-1].t_s < 1.5 else 7.5

    domain = Domain(distance, warn_z=3.0)
    session = ReplaySession(predictor=WindowPredictor(FakeWindow, predict, domain=domain))
    run_max(session, swarm_tlog(SwarmSpec(n_vehicles=1, duration_s=4.0)))
    report = session.report()
    preds = report["predictions"]
    assert [p["in_domain"] for p in preds] == [p["ood_z"] <= 3.0 for p in preds]
    assert any(p["in_domain"] for p in preds) and not all(p["in_domain"] for p in preds)
    summary = report["prediction_domain"]["1"]
    assert summary["in_domain"] is False and summary["ood_z_max"] == 7.5
    lines = session.domain_warnings(3.0)
    assert len(lines) == 1
    assert "system 1" in lines[0] and "threshold 3 z" in lines[0] and "unreliable" in lines[0]
    png = tmp_path / "ood.png"
    write_plot(session, png)
    assert png.stat().st_size > 0


def test_in_domain_predictions_give_no_warning() -> None:
    from groundlink.predict import Domain

    domain = Domain(lambda w: 0.9, warn_z=3.0, speed=lambda w: 20.0, min_speed_m_s=5.0)
    session = ReplaySession(
        predictor=WindowPredictor(FakeWindow, lambda w: (1.0, 1.0), domain=domain)
    )
    run_max(session, swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=3.0)))
    assert session.domain_warnings(3.0) == []
    assert all(p["in_domain"] for p in session.report()["predictions"])


def test_domain_check_reasons() -> None:
    from groundlink.predict import Domain

    slow = Domain(lambda w: 0.5, warn_z=3.0, speed=lambda w: 0.1, min_speed_m_s=5.0)
    assert slow.check([])[1:] == (
        False,
        "not flying: horizontal speed below 5 m/s, where the model has no training data",
    )
    assert Domain(lambda w: float("inf"), 3.0).check([])[1] is False
    assert Domain(lambda w: 3.5, 3.0).check([]) == (3.5, False, "far from the training data")
