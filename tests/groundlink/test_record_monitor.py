"""Record to a tlog pymavlink reads back; the monitor's plain view and textual UI (headless)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from pymavlink import mavutil

from groundlink.cli import main
from groundlink.fleet import FleetReducer
from groundlink.link import parse_endpoint
from groundlink.monitor.app import MonitorApp
from groundlink.monitor.view import render_plain
from groundlink.record import record
from groundlink.synth import SwarmSpec, swarm_frames
from groundlink.tlog import read_tlog

pytestmark = pytest.mark.usefixtures("mavutil_v2")


async def test_record_writes_a_tlog_mavutil_reads(tmp_path: Path) -> None:
    out = tmp_path / "rec.tlog"
    ready: asyncio.Future[tuple[str, int]] = asyncio.get_running_loop().create_future()
    stop = asyncio.Event()
    task = asyncio.create_task(
        record(parse_endpoint("udpin:127.0.0.1:0"), out, on_ready=ready.set_result, stop=stop)
    )
    host, port = await asyncio.wait_for(ready, 5.0)
    client = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=9)
    for i in range(20):
        client.mav.heartbeat_send(2, 3, 129, 5, 4, 3)
        client.mav.vfr_hud_send(1.0, 2.0 + i, 90, 40, 10.0, 0.0)
        await asyncio.sleep(0.005)
    await asyncio.sleep(0.3)
    stop.set()
    result = await asyncio.wait_for(task, 5.0)
    client.close()
    assert result.frames == 40
    frames, summary = read_tlog(out.read_bytes())
    assert summary.total == 40 and summary.bad_bytes == 0
    reader = mavutil.mavlink_connection(str(out))
    types = []
    while (msg := reader.recv_match()) is not None:
        types.append(msg.get_type())
    reader.close()
    assert types.count("HEARTBEAT") == 20 and types.count("VFR_HUD") == 20
    assert all(f.sysid == 9 for f in frames)


def _fed_reducer() -> tuple[FleetReducer, float]:
    r = FleetReducer()
    last = 0.0
    for f in swarm_frames(SwarmSpec(n_vehicles=5, duration_s=2.0, failing_sysids=(2,))):
        last = f.timestamp_us * 1e-6
        r.apply(f, last)
    return r, last


def test_plain_view_lists_every_system() -> None:
    r, last = _fed_reducer()
    text = render_plain(r.snapshot(last))
    lines = text.splitlines()
    assert lines[0].split()[0] == "sys"
    assert len([ln for ln in lines if " AUTO " in ln]) == 5
    assert any(ln.startswith("swarm: 5 vehicles") for ln in lines)
    assert "ALERT sys 2 soft_failure_predicted" in text


async def test_textual_monitor_headless() -> None:
    r, last = _fed_reducer()
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1)
    async with app.run_test() as pilot:
        await pilot.pause(0.3)
        from textual.widgets import DataTable, Static

        table = app.query_one("#systems", DataTable)
        assert table.row_count == 5
        summary = app.query_one("#summary", Static)
        assert "5 vehicles" in str(summary.render())
        alerts = str(app.query_one("#alerts", Static).render())
        assert "soft_failure_predicted" in alerts
        assert app.last_state is not None and app.last_state.summary.failing == 1
        await pilot.press("q")
    assert app.return_code is not None or not app.is_running


async def test_textual_monitor_live_source_over_udp() -> None:
    from groundlink.link import open_link
    from groundlink.monitor.live import pump

    reducer = FleetReducer()
    ready: asyncio.Future[tuple[str, int]] = asyncio.get_running_loop().create_future()

    async def source() -> None:
        link = await open_link(parse_endpoint("udpin:127.0.0.1:0"))
        ready.set_result(link.local_address)
        try:
            await pump(link, reducer)
        finally:
            await link.close()

    app = MonitorApp(reducer, source=source, refresh_s=0.1)
    async with app.run_test() as pilot:
        host, port = await asyncio.wait_for(ready, 5.0)
        client = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=3)
        for _ in range(5):
            client.mav.heartbeat_send(2, 3, 129, 5, 4, 3)
            await pilot.pause(0.02)
        await pilot.pause(0.3)
        client.close()
        from textual.widgets import DataTable

        assert app.query_one("#systems", DataTable).row_count == 1
        assert app.last_state is not None
        assert app.last_state.systems[0].mode == "LOITER"
        await pilot.press("q")


def test_cli_replay_report_and_plot(tlog_data_0: Path, tmp_path: Path) -> None:
    report, plot = tmp_path / "r.json", tmp_path / "p.png"
    rc = main(["replay", str(tlog_data_0), "--rate", "max", "--report", str(report),
               "--plot", str(plot)])  # fmt: skip
    assert rc == 0
    assert report.is_file() and plot.is_file()


def test_cli_replay_plain_shows_view(tlog_data_0: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tlog_data_0), "--rate", "max", "--plain"]) == 0
    assert "swarm: 1 vehicles" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["replay", "/nonexistent.tlog"],
        ["replay", "/nonexistent.tlog", "--forward", "bogus"],
        ["monitor", "--listen", "udpout:127.0.0.1:9", "--plain", "--duration", "0.1"],
        ["monitor", "--listen", "nonsense", "--plain"],
        ["record", "--listen", "udpin:127.0.0.1:x", "--out", "/tmp/x.tlog"],
    ],
)
def test_cli_errors_are_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0]


def test_cli_bad_rate_exits_nonzero(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", "x.tlog", "--rate", "fast"]) == 2
    assert "--rate" in capsys.readouterr().err


def test_cli_monitor_plain_bounded(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["monitor", "--listen", "udpin:127.0.0.1:0", "--plain", "--duration", "1.1"]) == 0
    captured = capsys.readouterr()
    assert "listening on 127.0.0.1:" in captured.err
    assert "swarm: 0 vehicles" in captured.out


def test_cli_record_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "r.tlog"
    assert main(["record", "--listen", "udpin:127.0.0.1:0", "--out", str(out),
                 "--duration", "0.3"]) == 0  # fmt: skip
    assert out.is_file()
    assert "0 frames" in capsys.readouterr().err


def test_recorded_tlog_is_read_by_mavlogdump(tmp_path: Path) -> None:
    import subprocess
    import sys

    from groundlink.synth import swarm_tlog

    path = tmp_path / "ours.tlog"
    path.write_bytes(swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=1.0)))
    _, summary = read_tlog(path.read_bytes())
    proc = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", "--quiet", "--show-types", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    if proc.returncode != 0 and "No module named" in proc.stderr:
        pytest.skip("mavlogdump not importable as a module")
    assert proc.returncode == 0, proc.stderr
    types = set(proc.stdout.split())
    assert {"HEARTBEAT", "ATTITUDE", "VFR_HUD"} <= types
    proc = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert len([ln for ln in proc.stdout.splitlines() if ln.strip()]) == summary.total


async def test_textual_monitor_shows_50_vehicles() -> None:
    r = FleetReducer()
    last = 0.0
    for f in swarm_frames(SwarmSpec(n_vehicles=50, duration_s=1.0)):
        last = f.timestamp_us * 1e-6
        r.apply(f, last)
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1)
    async with app.run_test(size=(220, 70)) as pilot:
        await pilot.pause(0.2)
        from textual.widgets import DataTable

        assert app.query_one("#systems", DataTable).row_count == 50
        await pilot.press("q")


async def test_textual_monitor_runs_a_replay(tlog_data_0: Path) -> None:
    from groundlink.replay import ReplaySession, replay

    session = ReplaySession()
    data = tlog_data_0.read_bytes()

    async def source() -> None:
        await replay(session, data, rate=None)

    app = MonitorApp(session.reducer, source=source, state_fn=session.state, refresh_s=0.1)
    async with app.run_test() as pilot:
        for _ in range(50):
            await pilot.pause(0.05)
            if session.counts.total == 1426:
                break
        await pilot.pause(0.2)
        assert session.counts.total == 1426
        assert app.last_state is not None and app.last_state.summary.messages == 1426
        await pilot.press("q")


async def test_textual_monitor_source_error_exits_cleanly() -> None:
    async def source() -> None:
        raise OSError("address already in use")

    app = MonitorApp(FleetReducer(), source=source, refresh_s=0.1)
    async with app.run_test() as pilot:
        await pilot.pause(0.2)
    assert isinstance(app.source_error, OSError)


def test_plain_view_shows_companion_text() -> None:
    r, last = _fed_reducer()
    assert "sys 2 companion: soft failure predicted" in render_plain(r.snapshot(last))
