"""The ground view driven by textual's Pilot: layout at 80/120 columns, stable selection, log
pane, OOD marks, RTL/LAND confirmation; and the layout rules of the pure view."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from textual.widgets import DataTable, RichLog, Static

from companion.mavlink.dialect import mavlink2 as m
from companion.mavlink.names import OOD_WARN_Z
from groundlink.cli import main
from groundlink.fleet import FleetReducer
from groundlink.monitor.app import ConfirmScreen, MonitorApp
from groundlink.monitor.commands import MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH
from groundlink.monitor.view import (
    ALL_COLUMNS,
    OOD_MARK,
    columns_for_width,
    render_plain,
)
from groundlink.synth import SwarmSpec, swarm_frames, swarm_tlog
from groundlink.tlog import StreamParser

ESSENTIAL = {"sys", "bat", "ttf", "dls", "alert"}


def _fed(n: int = 5, failing: tuple[int, ...] = (2,)) -> tuple[FleetReducer, float]:
    r = FleetReducer()
    last = 0.0
    for f in swarm_frames(SwarmSpec(n_vehicles=n, duration_s=2.0, failing_sysids=failing)):
        last = f.timestamp_us * 1e-6
        r.apply(f, last)
    return r, last


def _send(r: FleetReducer, sysid: int, compid: int, msg: Any, now: float) -> None:
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    for f in StreamParser().feed(bytes(msg.pack(mav)), 0):
        r.apply(f, now)


class FakeCommander:
    def __init__(self) -> None:
        self.sent: list[tuple[int, int]] = []
        self.ticks = 0

    def request(self, sysid: int, command: int) -> None:
        self.sent.append((sysid, command))

    def tick(self) -> None:
        self.ticks += 1


@pytest.mark.parametrize("width", [60, 80, 100, 120, 200])
def test_essential_columns_fit_every_width(width: int) -> None:
    cols = columns_for_width(width)
    assert {c.key for c in cols} >= ESSENTIAL
    if width >= 80:
        assert sum(c.width + 2 for c in cols) <= width - 2
    assert [c.key for c in cols] == [c.key for c in ALL_COLUMNS if c in cols]  # display order


def test_every_header_with_a_quantity_has_its_unit() -> None:
    headers = {c.key: c.header for c in ALL_COLUMNS}
    units = {"bat": "%", "volts": "V", "amps": "A", "gspd": "m/s", "alt": "m", "dist": "m",
             "eta": "s", "ttf": "s", "cmd": "m/s", "loss": "%"}  # fmt: skip
    for key, unit in units.items():
        assert headers[key].endswith(unit), (key, headers[key])


@pytest.mark.parametrize("width", [80, 120])
async def test_tui_layout_at_80_and_120_columns(width: int) -> None:
    r, last = _fed()
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1)
    async with app.run_test(size=(width, 30)) as pilot:
        await pilot.pause(0.2)
        table = app.query_one("#systems", DataTable)
        keys = [str(c.key.value) for c in table.ordered_columns]
        assert set(keys) >= ESSENTIAL
        if width == 120:
            assert {"gps", "health", "leg", "eta"} <= set(keys)
        assert table.row_count == 5
        # the alert and the prediction of drone 2 are on screen
        row = table.get_row("2")
        cells = dict(zip(keys, (str(c) for c in row), strict=True))
        assert cells["alert"] == "PRED" and cells["ttf"] == "42" and cells["dls"] == "0.14"
        assert sum(c.get_render_width(table) for c in table.ordered_columns) <= width
        await pilot.press("q")


async def test_cursor_stays_on_the_selected_vehicle_across_refreshes() -> None:
    r, last = _fed()
    now = [last]
    app = MonitorApp(r, clock=lambda: now[0], refresh_s=0.05)
    async with app.run_test(size=(120, 30)) as pilot:
        await pilot.pause(0.1)
        await pilot.press("down", "down", "down")
        assert app.selected_sysid() == 4
        for k in range(5):  # new telemetry and a new system (sysid 7) arrive
            now[0] += 1.0
            _send(r, 3, 1, m.MAVLink_vfr_hud_message(1, 2.0 + k, 0, 0, 30.0, 0), now[0])
            await pilot.pause(0.1)
        _send(r, 7, 1, m.MAVLink_heartbeat_message(2, 3, 129, 5, 4, 3), now[0])
        await pilot.pause(0.15)
        table = app.query_one("#systems", DataTable)
        assert table.row_count == 6
        assert app.selected_sysid() == 4
        assert "sys 4 QUADROTOR" in str(app.query_one("#detail", Static).render())
        await pilot.press("q")


async def test_log_pane_shows_vehicle_and_companion_messages() -> None:
    r, last = _fed()
    _send(r, 3, 1, m.MAVLink_statustext_message(3, b"PreArm: GPS not healthy"), last)
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1)
    async with app.run_test(size=(120, 30)) as pilot:
        await pilot.pause(0.2)
        log = app.query_one("#log", RichLog)
        text = "\n".join(line.text for line in log.lines)
        assert "sys 3 vehicle ERROR PreArm: GPS not healthy" in text
        assert "sys 2 companion WARN event: soft failure predicted" in text
        n = len(log.lines)
        await pilot.pause(0.3)  # refreshes append nothing new
        assert len(log.lines) == n
        await pilot.press("q")


async def test_out_of_distribution_prediction_is_marked() -> None:
    r, last = _fed()
    _send(r, 2, 191, m.MAVLink_named_value_float_message(0, b"OOD", 6.5), last)
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1)
    async with app.run_test(size=(80, 30)) as pilot:
        await pilot.pause(0.2)
        table = app.query_one("#systems", DataTable)
        keys = [str(c.key.value) for c in table.ordered_columns]
        cells = dict(zip(keys, table.get_row("2"), strict=True))
        assert str(cells["ttf"]) == "42" + OOD_MARK and "dim" in str(cells["ttf"].style)
        assert str(cells["alert"]) == "PRED" + OOD_MARK
        alerts = str(app.query_one("#alerts", Static).render())
        assert f"sys 2: prediction outside training data (OOD z 6.5 > {OOD_WARN_Z:g})" in alerts
        await pilot.press("q")
    assert "outside training data" in render_plain(r.snapshot(last))


async def test_rtl_asks_for_confirmation_then_commands_the_selected_vehicle() -> None:
    r, last = _fed()
    commander = FakeCommander()
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1, commander=commander)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause(0.1)
        await pilot.press("down", "down")
        await pilot.press("r")
        await pilot.pause(0.05)
        assert isinstance(app.screen, ConfirmScreen)
        assert "Send RTL to vehicle 3 (QUADROTOR, AUTO)?" in app.screen.question
        await pilot.press("n")
        await pilot.pause(0.05)
        assert commander.sent == []
        await pilot.press("r")
        await pilot.pause(0.05)
        await pilot.press("r", "l")  # no second dialog on top of the first
        await pilot.press("y")
        await pilot.pause(0.05)
        assert not isinstance(app.screen, ConfirmScreen)
        await pilot.press("l")
        await pilot.pause(0.05)
        await pilot.click("#yes")
        await pilot.pause(0.05)
        assert commander.sent == [(3, MAV_CMD_NAV_RETURN_TO_LAUNCH), (3, MAV_CMD_NAV_LAND)]
        assert commander.ticks > 0
        await pilot.press("q")


async def test_commands_are_disabled_without_a_commander() -> None:
    r, last = _fed()
    app = MonitorApp(r, clock=lambda: last, refresh_s=0.1, commands_off="replay: disabled")
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause(0.1)
        await pilot.press("r")
        await pilot.pause(0.05)
        assert not isinstance(app.screen, ConfirmScreen)
        assert app.sub_title == "replay: disabled"
        await pilot.press("q")


def test_monitor_replay_plain(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "swarm.tlog"
    path.write_bytes(swarm_tlog(SwarmSpec(n_vehicles=3, duration_s=2.0, failing_sysids=(1,))))
    assert main(["monitor", "--replay", str(path), "--rate", "max", "--plain"]) == 0
    out = capsys.readouterr().out
    assert "swarm: 3 vehicles" in out and "ALERT sys 1 soft_failure_predicted" in out
    assert "sys 1 companion WARN event: soft failure predicted" in out


def test_monitor_replay_missing_file_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["monitor", "--replay", "/nonexistent.tlog", "--plain"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["groundlink monitor: error: no such tlog: /nonexistent.tlog"]


def test_health_cell_abbreviates_many_problems() -> None:
    r = FleetReducer()
    _send(r, 1, 1, m.MAVLink_heartbeat_message(2, 3, 1, 0, 3, 3), 0.0)
    bad = 8 | 256 | 2097152  # BARO, LASER, AHRS present and enabled, none healthy
    _send(r, 1, 1, m.MAVLink_sys_status_message(bad, bad, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0), 0.0)
    state = r.snapshot(0.0)
    health = next(c for c in ALL_COLUMNS if c.key == "health")
    assert health.cell(state.systems[0]) == "BARO+2"
    from groundlink.monitor.view import detail_lines

    assert "health BARO LASER AHRS" in detail_lines(state.systems[0], state)
