"""A re-armable one-shot timer on the running asyncio loop (shared by the IO edges)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable


class LoopTimer:
    """Calls ``callback`` at an absolute loop time; ``arm`` replaces any earlier deadline.

    Parameters
    ----------
    loop : asyncio.AbstractEventLoop
        The loop whose ``time()`` is the protocol cores' clock.
    callback : callable
        Called with no arguments when the deadline is reached.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, callback: Callable[[], None]) -> None:
        self._loop = loop
        self._callback = callback
        self._handle: asyncio.TimerHandle | None = None
        self._when: float | None = None

    def arm(self, when: float | None) -> None:
        """Fire at ``when`` (loop time); None cancels."""
        same = when is not None and self._when is not None and abs(when - self._when) < 1e-6
        if same and self._handle is not None:
            return
        self.cancel()
        if when is None:
            return
        self._when = when
        self._handle = self._loop.call_at(max(when, self._loop.time()), self._fire)

    def _fire(self) -> None:
        self._handle = None
        self._when = None
        self._callback()

    def cancel(self) -> None:
        """Cancel the pending call, if any."""
        if self._handle is not None:
            self._handle.cancel()
        self._handle = None
        self._when = None
