"""Lifecycle shared by the asyncio edges (vehicle link, peer link).

:class:`LoopEdge` holds the loop, one :class:`~companion.io._timer.LoopTimer`, the transport and
its background re-open: when the transport is lost it is re-opened every ``reopen_delay_s``
until it is back or the edge is closed. :class:`DatagramForwarder` hands a UDP socket's
datagrams, errors and loss to callbacks; :func:`deliver` calls an application's event handler
so that a bug there is logged and never stops the edge.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from types import TracebackType
from typing import Any, Generic, Self, TypeVar

from companion.io._timer import LoopTimer

Addr = tuple[str, int]
T = TypeVar("T", bound=asyncio.BaseTransport)
E = TypeVar("E")


def deliver(handler: Callable[[E], None], event: E, log: logging.Logger, what: str) -> None:
    """Call ``handler(event)``; an exception is logged (``what`` names the handler), not raised."""
    try:
        handler(event)
    except Exception:  # an application bug must not kill the edge
        log.exception("%s handler failed on %r", what, event)


class DatagramForwarder(asyncio.DatagramProtocol):
    """A UDP protocol that forwards to its owner's callbacks."""

    def __init__(
        self,
        on_datagram: Callable[[bytes, Addr], None],
        on_error: Callable[[], None],
        on_lost: Callable[[], None],
    ) -> None:
        self._on_datagram = on_datagram
        self._on_error = on_error
        self._on_lost = on_lost

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        self._on_error()  # e.g. ICMP port unreachable on udpout: keep going

    def connection_lost(self, exc: Exception | None) -> None:
        self._on_lost()


class LoopEdge(Generic[T]):
    """Loop clock, timer, transport and its background re-open, ``async with``.

    Subclasses implement ``start`` (set ``_loop`` and ``_timer``, then ``_open``), ``_open``
    (create the transport, set ``_transport``) and ``reopen_delay_s``; ``close`` calls
    :meth:`_close_io`.
    """

    _log: logging.Logger = logging.getLogger(__name__)

    def __init__(self) -> None:
        self.socket_errors = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._timer: LoopTimer | None = None
        self._transport: T | None = None
        self._closing = False
        self._reopen_task: asyncio.Task[None] | None = None
        self._last_reopen_error = ""

    @property
    def reopen_delay_s(self) -> float:
        """Delay between re-open attempts."""
        raise NotImplementedError

    def _label(self) -> str:
        """What the log calls this edge's socket."""
        raise NotImplementedError

    async def _open(self) -> None:
        raise NotImplementedError

    async def start(self) -> None:
        """Open the transport and start the timers."""
        raise NotImplementedError

    async def close(self) -> None:
        """Stop timers and close the socket."""
        await self._close_io()

    def _reopened(self) -> None:
        """Called after a successful re-open."""

    def _now(self) -> float:
        assert self._loop is not None
        return self._loop.time()

    def _on_error(self) -> None:
        self.socket_errors += 1

    def _on_lost(self) -> None:
        self._transport = None
        if not self._closing:
            self._schedule_reopen()

    def _schedule_reopen(self) -> None:
        if self._closing or self._loop is None:
            return
        if self._reopen_task is None or self._reopen_task.done():
            self._reopen_task = self._loop.create_task(self._reopen())

    async def _reopen(self) -> None:
        """Re-open every ``reopen_delay_s``; a failure is logged once per distinct reason (one
        line per change of state, not one per attempt)."""
        while not self._closing and self._transport is None:
            await asyncio.sleep(self.reopen_delay_s)
            try:
                await self._open()
            except OSError as exc:
                reason = str(exc)
                if reason != self._last_reopen_error:
                    self._log.warning("%s: %s; retrying", self._label(), reason)
                    self._last_reopen_error = reason
                else:
                    self._log.debug("%s: %s; retrying", self._label(), reason)
                continue
            self._last_reopen_error = ""
            self._reopened()

    async def _close_io(self) -> None:
        self._closing = True
        if self._timer is not None:
            self._timer.cancel()
        if self._reopen_task is not None:
            self._reopen_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reopen_task
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()
