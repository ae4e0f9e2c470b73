"""The textual ground view: one row per vehicle, its detail, alerts, and the message log.

The table keeps its rows: cells are updated in place each refresh and the cursor stays on the
selected vehicle (rows are keyed by system id). The columns follow the terminal width
(:func:`~groundlink.monitor.view.columns_for_width`). ``r`` / ``l`` ask for confirmation, then
send RTL / LAND to the selected vehicle (live only; a replay has nothing to command).
"""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from typing import Any, ClassVar, Protocol

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.events import Resize
from textual.screen import ModalScreen
from textual.widgets import Button, DataTable, Footer, Header, Label, RichLog, Static

from groundlink.fleet import FleetReducer, FleetState, LogEntry, SystemState
from groundlink.monitor.commands import (
    COMMAND_NAMES,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
)
from groundlink.monitor.view import (
    ALERT_COLUMN_KEY,
    OOD_LEGEND,
    Column,
    alert_kinds,
    alert_line,
    columns_for_width,
    detail_lines,
    log_line,
    mission_clock_s,
    ood_lines,
    summary_line,
    system_cells,
)

PREDICTION_KEYS = frozenset({"ttf", "upt", "dls", "sls"})
LEGEND = "?: outside training data · ETA E/L: early/late vs window · r RTL, l LAND (confirm)"
_SEVERITY_STYLE = {0: "bold red", 1: "bold red", 2: "bold red", 3: "red", 4: "yellow"}


class Commander(Protocol):
    """Sends commands for the view (a :class:`~groundlink.monitor.live.LiveCommander`)."""

    def request(self, sysid: int, command: int) -> None: ...

    def tick(self) -> None: ...


class ConfirmScreen(ModalScreen[bool]):
    """``Send RTL to vehicle 3?`` with Yes / No (``y`` / ``n``, Escape = No)."""

    CSS = """
    ConfirmScreen { align: center middle; }
    #dialog { width: 60; height: auto; padding: 1 2; border: thick $warning; background: $panel; }
    #question { width: 100%; margin-bottom: 1; }
    #buttons { width: 100%; height: auto; align-horizontal: center; }
    #buttons Button { margin: 0 1; }
    """
    BINDINGS: ClassVar[list[Any]] = [
        Binding("y", "answer(True)", "Yes"),
        Binding("n", "answer(False)", "No"),
        Binding("escape", "answer(False)", "No"),
    ]

    def __init__(self, question: str) -> None:
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(self.question, id="question")
            with Horizontal(id="buttons"):
                yield Button("Yes (y)", variant="warning", id="yes")
                yield Button("No (n)", variant="primary", id="no")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class MonitorApp(App[None]):
    """Shows a :class:`~groundlink.fleet.FleetReducer`'s state, refreshed ``refresh_s``.

    Parameters
    ----------
    reducer
        The fleet state to show (fed elsewhere, or by ``source``).
    source
        A coroutine factory run as a worker while the app runs (e.g. the UDP pump or a replay).
    clock
        ``now`` for the snapshots (UNIX seconds live; the log time in replay).
    duration_s
        Quit after this many seconds (``None``: until ``q``).
    state_fn
        Takes the snapshot instead of ``reducer.snapshot(clock())`` (a replay's own clock).
    commander
        Sends RTL/LAND; ``None``: commands disabled (``commands_off`` says why).
    """

    TITLE = "groundlink monitor"
    CSS = """
    #summary { height: auto; max-height: 2; padding: 0 1; background: $boost; }
    #systems { height: auto; max-height: 60%; }
    #detail { height: auto; max-height: 8; padding: 0 1; background: $surface; }
    #legend { height: 1; padding: 0 1; color: $text-muted; }
    #alerts { height: auto; max-height: 5; padding: 0 1; color: $error; }
    #log { height: 1fr; min-height: 4; border-top: solid $primary; }
    """
    BINDINGS: ClassVar[list[Any]] = [
        Binding("q", "quit", "Quit"),
        Binding("r", "command('rtl')", "RTL"),
        Binding("l", "command('land')", "LAND"),
    ]

    def __init__(
        self,
        reducer: FleetReducer,
        *,
        source: Callable[[], Awaitable[None]] | None = None,
        clock: Callable[[], float] = time.time,
        duration_s: float | None = None,
        refresh_s: float = 0.5,
        state_fn: Callable[[], FleetState] | None = None,
        commander: Commander | None = None,
        commands_off: str = "commands are disabled",
    ) -> None:
        super().__init__()
        self.reducer = reducer
        self._source = source
        self._clock = clock
        self._duration_s = duration_s
        self._refresh_s = refresh_s
        self._state_fn = state_fn
        self.commander = commander
        self.commands_off = commands_off
        self.last_state: FleetState | None = None
        self.source_error: Exception | None = None
        """Set when ``source`` failed (e.g. the port is in use); the app then exits."""
        self._columns: tuple[Column, ...] = ()
        self._rows: tuple[str, ...] = ()
        self._cells: dict[str, tuple[Text, ...]] = {}
        self._log_seq = 0

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static("swarm: waiting for telemetry", id="summary")
        yield DataTable(id="systems", zebra_stripes=True, cursor_type="row")
        yield Static("", id="detail")
        yield Static(LEGEND, id="legend")
        yield Static("", id="alerts")
        yield RichLog(id="log", max_lines=500, wrap=False, markup=False)
        yield Footer()

    def on_mount(self) -> None:
        self.set_interval(self._refresh_s, self.refresh_view)
        self.set_interval(0.2, self._tick_commands)
        if self.commander is None:
            self.sub_title = self.commands_off
        if self._source is not None:
            self.run_worker(self._run_source(), exclusive=True, group="source")
        if self._duration_s is not None:
            self.set_timer(self._duration_s, self.exit)
        self.refresh_view()

    def attach_commander(self, commander: Commander | None) -> None:
        """Enable (or, with ``None``, disable) commands, e.g. once the link is open."""
        self.commander = commander
        self.sub_title = "" if commander is not None else self.commands_off

    def _tick_commands(self) -> None:
        if self.commander is not None:
            self.commander.tick()

    def on_resize(self, event: Resize) -> None:
        self.refresh_view()

    async def _run_source(self) -> None:
        assert self._source is not None
        try:
            await self._source()
        except Exception as exc:  # reported by the CLI as one line after the app exits
            self.source_error = exc
            self.exit()

    # ------------------------------------------------------------------ selection
    def selected_sysid(self) -> int | None:
        """The system id of the row under the cursor."""
        table = self.query_one("#systems", DataTable)
        if table.row_count == 0:
            return None
        row = table.cursor_row
        if not 0 <= row < len(self._rows):
            return None
        return int(self._rows[row])

    def _selected_state(self) -> SystemState | None:
        sysid = self.selected_sysid()
        if sysid is None or self.last_state is None:
            return None
        return next((s for s in self.last_state.systems if s.sysid == sysid), None)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self._show_detail()

    # ------------------------------------------------------------------ commands
    def action_command(self, which: str) -> None:
        if isinstance(self.screen, ConfirmScreen):
            return  # one question at a time
        command = MAV_CMD_NAV_RETURN_TO_LAUNCH if which == "rtl" else MAV_CMD_NAV_LAND
        name = COMMAND_NAMES[command]
        if self.commander is None:
            self.notify(f"{name}: {self.commands_off}", severity="warning")
            return
        s = self._selected_state()
        if s is None or s.is_gcs:
            self.notify(f"{name}: select a vehicle first", severity="warning")
            return
        what = f"vehicle {s.sysid} ({s.vehicle_type or '?'}, {s.mode or '-'})"
        commander = self.commander

        def answered(yes: bool | None) -> None:
            if yes:
                commander.request(s.sysid, command)
                self.refresh_view()

        self.push_screen(ConfirmScreen(f"Send {name} to {what}?"), answered)

    # ------------------------------------------------------------------ drawing
    def _styled(
        self, s: SystemState, columns: tuple[Column, ...], kinds: list[str]
    ) -> tuple[Text, ...]:
        ood = s.companion is not None and s.companion.out_of_domain
        out = []
        for col, cell in zip(columns, system_cells(s, columns, kinds), strict=True):
            style = ""
            if col.key == "sys" and kinds:
                style = "bold red"
            elif col.key == ALERT_COLUMN_KEY and kinds:
                style = "bold red" if kinds[0] != "soft_failure_predicted" else "bold yellow"
            elif col.key in PREDICTION_KEYS and ood:
                style = "dim italic"
            elif col.key == "amps" and s.battery_a is not None and s.battery_a < 0:
                style = "green"
            elif col.key == "health" and s.health is not None and not s.health.ok:
                style = "yellow"
            out.append(Text(cell, style=style, justify="right"))
        return tuple(out)

    def refresh_view(self) -> None:
        """Take a snapshot and update the table in place, the detail, alerts and log."""
        state = self._state_fn() if self._state_fn else self.reducer.snapshot(self._clock())
        self.last_state = state
        table = self.query_one("#systems", DataTable)
        width = table.size.width or self.size.width
        columns = columns_for_width(width)
        kinds = alert_kinds(state)
        rows = {
            str(s.sysid): self._styled(s, columns, kinds.get(s.sysid, [])) for s in state.systems
        }
        keys = tuple(rows)
        if columns != self._columns or keys != self._rows:
            selected = self.selected_sysid()
            table.clear(columns=True)
            for c in columns:
                header = Text(c.header, justify="right")
                table.add_column(header, key=c.key, width=max(c.width, len(c.header)))
            for key, cells in rows.items():
                table.add_row(*cells, key=key)
            self._columns, self._rows = columns, keys
            if selected is not None and str(selected) in rows:
                table.move_cursor(row=keys.index(str(selected)), scroll=False)
        else:
            for key, cells in rows.items():
                old = self._cells.get(key, ())
                for i, (col, cell) in enumerate(zip(columns, cells, strict=True)):
                    if i >= len(old) or old[i] != cell:
                        table.update_cell(key, col.key, cell)
        self._cells = rows
        self.query_one("#summary", Static).update(
            summary_line(state.summary, mission_clock_s(state))
        )
        alerts = [alert_line(a) for a in state.alerts] + ood_lines(state)
        if ood_lines(state):
            alerts.append(OOD_LEGEND)
        self.query_one("#alerts", Static).update("\n".join(alerts))
        self._append_log(state.log)
        self._show_detail()

    def _append_log(self, entries: tuple[LogEntry, ...]) -> None:
        pane = self.query_one("#log", RichLog)
        for e in entries:
            if e.seq <= self._log_seq:
                continue
            self._log_seq = e.seq
            pane.write(Text(log_line(e), style=_SEVERITY_STYLE.get(e.severity, "")))

    def _show_detail(self) -> None:
        s = self._selected_state()
        text = (
            ""
            if s is None or self.last_state is None
            else "\n".join(detail_lines(s, self.last_state))
        )
        self.query_one("#detail", Static).update(text)
