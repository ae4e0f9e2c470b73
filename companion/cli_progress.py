"""One progress display for every long command: a ``rich`` bar with total and ETA on a terminal.

Use :func:`progress` as a context manager; it yields an ``advance(n)`` callable::

    with progress(len(data), "replay small.tlog", unit="B") as advance:
        for chunk in work:
            ...
            advance(len(chunk))

Where it draws (always stderr, so stdout stays a command's primary output):

* stderr is a terminal: a live ``rich.progress`` bar (description, bar, percent, done/total with
  the unit, elapsed, ETA), redrawn at most :data:`REFRESH_S` apart and left on screen at the end;
* stderr is not a terminal (CI, pipes, files): a plain line ``description: done/total unit (pct%)
  elapsed 12 s, ETA 30 s`` at most every ``every_s`` seconds, and one at the end;
* ``enabled=False`` (``-q``): nothing.

The display never reads a clock of its own beyond ``clock`` (default :func:`time.monotonic`), so
tests pass a fake one. :class:`Progress` is the same thing as an object with ``update(done)``
for callers that report absolute counts (``tools._cli.request_progress``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Final, TextIO

if TYPE_CHECKING:
    from rich.progress import Progress as RichProgress
    from rich.progress import TaskID

REFRESH_S: Final = 0.1
"""Minimum wall time between two redraws of the live bar."""

PLAIN_EVERY_S: Final = 5.0
"""Default minimum wall time between two plain progress lines (not a terminal)."""


def _fmt_s(seconds: float) -> str:
    s = round(max(seconds, 0.0))
    if s < 60:
        return f"{s} s"
    m, s = divmod(s, 60)
    if m < 60:
        return f"{m}:{s:02d} min"
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d} h"


def _fmt_count(n: float, unit: str) -> str:
    if unit == "B":
        for factor, name in ((1e9, "GB"), (1e6, "MB"), (1e3, "kB")):
            if n >= factor:
                return f"{n / factor:.1f} {name}"
        return f"{n:.0f} B"
    text = f"{n:.0f}" if float(n).is_integer() else f"{n:.1f}"
    return f"{text} {unit}" if unit else text


class Progress:
    """A progress display for ``total`` units of work (see the module docstring).

    Parameters
    ----------
    total
        Units of work in all (``None``: unknown, no percent or ETA).
    description
        What is being done, e.g. ``"replay small.tlog"``.
    unit
        Unit of the counts (``"B"`` shows kB/MB; ``"requests"``, ``"frames"`` ...).
    enabled
        ``False`` draws nothing (``-q``).
    stream
        Where to draw (default ``sys.stderr``).
    every_s
        Minimum seconds between plain lines when ``stream`` is not a terminal.
    clock
        Monotonic clock in seconds.
    """

    def __init__(
        self,
        total: float | None,
        description: str,
        *,
        unit: str = "",
        enabled: bool = True,
        stream: TextIO | None = None,
        every_s: float = PLAIN_EVERY_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = total if total is None or total > 0 else None
        self.description = description
        self.unit = unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s
        self.clock = clock
        self.done = 0.0
        self._start = clock()
        self._last_draw: float | None = None if enabled and _isatty(self.stream) else self._start
        """Plain lines start ``every_s`` after the start: a quick job prints only its last."""
        self._drawn_done: float | None = None
        self._rich: RichProgress | None = None
        self._task: TaskID | None = None
        self._closed = False
        if enabled and _isatty(self.stream):
            self._rich_start()

    # ------------------------------------------------------------------ public
    def advance(self, n: float = 1) -> None:
        """Add ``n`` units of work done."""
        self.update(self.done + n)

    def update(self, done: float) -> None:
        """Set the units of work done so far."""
        if not self.enabled or self._closed:
            self.done = done
            return
        self.done = done
        now = self.clock()
        if self._rich is not None:
            if self._last_draw is None or now - self._last_draw >= REFRESH_S:
                self._last_draw = now
                self._rich_update()
        elif self._last_draw is None or now - self._last_draw >= self.every_s:
            self._last_draw = now
            self._plain_line(now)

    def close(self) -> None:
        """Draw the final state (once)."""
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self._rich is not None:
            self._rich_update()
            self._rich.stop()
        elif self._drawn_done != self.done:
            self._plain_line(self.clock())

    def eta_s(self, now: float | None = None) -> float | None:
        """Seconds left at the mean rate so far (``None`` without a total or any progress)."""
        if self.total is None or self.done <= 0:
            return None
        elapsed = (now if now is not None else self.clock()) - self._start
        return max(0.0, elapsed * (self.total - self.done) / self.done)

    def line(self, now: float | None = None) -> str:
        """The plain progress line for the current state."""
        t = now if now is not None else self.clock()
        elapsed = t - self._start
        head = f"{self.description}: {_fmt_count(self.done, self.unit)}"
        if self.total is not None:
            pct = 100.0 * min(self.done, self.total) / self.total
            done = _fmt_count(self.done, "") if self.unit != "B" else _fmt_count(self.done, "B")
            head = f"{self.description}: {done}/{_fmt_count(self.total, self.unit)} ({pct:.0f}%)"
        tail = f"elapsed {_fmt_s(elapsed)}"
        eta = self.eta_s(t)
        if eta is not None and self.total is not None and self.done < self.total:
            tail += f", ETA {_fmt_s(eta)}"
        return f"{head} {tail}"

    # ------------------------------------------------------------------ drawing
    def _plain_line(self, now: float) -> None:
        self._drawn_done = self.done
        print(self.line(now), file=self.stream, flush=True)

    def _rich_start(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            DownloadColumn,
            MofNCompleteColumn,
            TaskProgressColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        count = (
            DownloadColumn()
            if self.unit == "B"
            else MofNCompleteColumn()
            if self.total is not None
            else TextColumn("{task.completed:.0f}")
        )
        columns = [
            TextColumn("{task.description}"),
            BarColumn(),
            TaskProgressColumn(),
            count,
            TextColumn(self.unit if self.unit != "B" else ""),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
        ]
        bar = RichProgress(
            *columns,
            console=Console(file=self.stream, stderr=self.stream is sys.stderr),
            auto_refresh=False,
            redirect_stdout=False,
            redirect_stderr=False,
            get_time=self.clock,
        )
        bar.start()
        self._task = bar.add_task(self.description, total=self.total)
        self._rich = bar

    def _rich_update(self) -> None:
        if self._rich is not None and self._task is not None:
            self._rich.update(self._task, completed=self.done, refresh=True)


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


@contextmanager
def progress(
    total: float | None,
    description: str,
    unit: str = "",
    enabled: bool = True,
    *,
    stream: TextIO | None = None,
    every_s: float = PLAIN_EVERY_S,
    clock: Callable[[], float] = time.monotonic,
) -> Iterator[Callable[[float], None]]:
    """Show progress of ``total`` units while the block runs; yields ``advance(n)``.

    See :class:`Progress` for the parameters and the module docstring for where it draws. The
    final state is drawn when the block ends, also on an exception.
    """
    p = Progress(
        total, description, unit=unit, enabled=enabled, stream=stream, every_s=every_s, clock=clock
    )
    try:
        yield p.advance
    finally:
        p.close()
