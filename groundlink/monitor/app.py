"""The textual monitor: one row per system, a swarm summary line and the active alerts."""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from typing import Any, ClassVar

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Footer, Header, Static

from groundlink.fleet import FleetReducer, FleetState
from groundlink.monitor.view import (
    COLUMNS,
    alert_line,
    companion_lines,
    summary_line,
    system_row,
)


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
    """

    TITLE = "groundlink monitor"
    CSS = """
    #summary { height: 1; padding: 0 1; background: $boost; }
    #alerts { height: auto; max-height: 8; padding: 0 1; color: $error; }
    """
    BINDINGS: ClassVar[list[Any]] = [Binding("q", "quit", "Quit")]

    def __init__(
        self,
        reducer: FleetReducer,
        *,
        source: Callable[[], Awaitable[None]] | None = None,
        clock: Callable[[], float] = time.time,
        duration_s: float | None = None,
        refresh_s: float = 0.5,
        state_fn: Callable[[], FleetState] | None = None,
    ) -> None:
        super().__init__()
        self.reducer = reducer
        self._source = source
        self._clock = clock
        self._duration_s = duration_s
        self._refresh_s = refresh_s
        self._state_fn = state_fn
        self.last_state: FleetState | None = None
        self.source_error: Exception | None = None
        """Set when ``source`` failed (e.g. the port is in use); the app then exits."""

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static("swarm: waiting for telemetry", id="summary")
        yield DataTable(id="systems", zebra_stripes=True, cursor_type="row")
        yield Static("", id="alerts")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one("#systems", DataTable)
        table.add_columns(*COLUMNS)
        self.set_interval(self._refresh_s, self.refresh_view)
        if self._source is not None:
            self.run_worker(self._run_source(), exclusive=True, group="source")
        if self._duration_s is not None:
            self.set_timer(self._duration_s, self.exit)
        self.refresh_view()

    async def _run_source(self) -> None:
        assert self._source is not None
        try:
            await self._source()
        except Exception as exc:  # reported by the CLI as one line after the app exits
            self.source_error = exc
            self.exit()

    def refresh_view(self) -> None:
        """Take a snapshot and redraw the table, summary and alerts."""
        state = self._state_fn() if self._state_fn else self.reducer.snapshot(self._clock())
        self.last_state = state
        table = self.query_one("#systems", DataTable)
        table.clear()
        alerting = {a.sysid for a in state.alerts}
        for s in state.systems:
            row = system_row(s)
            cells: list[str | Text] = list(row)
            if s.sysid in alerting:
                cells[0] = Text(row[0], style="bold red")
            table.add_row(*cells, key=str(s.sysid))
        self.query_one("#summary", Static).update(summary_line(state.summary))
        alerts = "\n".join([alert_line(a) for a in state.alerts] + companion_lines(state))
        self.query_one("#alerts", Static).update(alerts)
