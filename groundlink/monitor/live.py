"""The asyncio edge of the monitor: bytes from a link -> frames -> the fleet reducer."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from groundlink.fleet import FleetReducer
from groundlink.link import Link
from groundlink.tlog import StreamParser


async def pump(
    link: Link,
    reducer: FleetReducer,
    *,
    parser: StreamParser | None = None,
    clock: Callable[[], float] = time.time,
    stop: asyncio.Event | None = None,
) -> None:
    """Feed every valid frame arriving on ``link`` into ``reducer`` until ``stop`` is set."""
    p = parser or StreamParser()
    stop_event = stop or asyncio.Event()
    while not stop_event.is_set():
        chunk = await link.recv(0.2)
        if chunk is None:
            continue
        now = clock()
        for frame in p.feed(chunk, int(now * 1e6)):
            reducer.apply(frame, now)
