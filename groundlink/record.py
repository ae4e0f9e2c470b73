"""``groundlink record``: listen on a MAVLink link and write a standard tlog.

Each valid frame is written as its arrival time (8-byte big-endian µs UNIX time) followed by the
frame bytes, which is what MAVProxy, QGroundControl and ``mavutil`` read. Bytes that are not part
of a valid frame are dropped and counted.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from groundlink.link import Endpoint, open_link
from groundlink.tlog import StreamParser, encode_record


@dataclass(frozen=True)
class RecordResult:
    """What a recording wrote."""

    path: str
    frames: int
    bytes_written: int
    bad_bytes: int
    duration_s: float


async def record(
    endpoint: Endpoint,
    out: Path,
    *,
    duration_s: float | None = None,
    clock: Callable[[], float] = time.time,
    on_ready: Callable[[tuple[str, int]], None] | None = None,
    stop: asyncio.Event | None = None,
    progress: Callable[[str], None] | None = None,
) -> RecordResult:
    """Record ``endpoint`` into ``out`` until ``duration_s`` elapses or ``stop`` is set.

    Parameters
    ----------
    endpoint
        Where to listen (``udpin``, ``tcpin``) or connect (``tcp``, ``udpout``).
    out
        The tlog to write (overwritten).
    duration_s
        Stop after this many seconds (``None``: until ``stop`` or Ctrl-C).
    clock
        UNIX time in seconds, stamped on each frame.
    on_ready
        Called with the bound local address once listening.
    stop
        Set it to end the recording.
    progress
        Called with a status line every 5 s (``None``: quiet).
    """
    link = await open_link(endpoint)
    if on_ready is not None:
        on_ready(link.local_address)
    parser = StreamParser()
    written = 0
    loop = asyncio.get_running_loop()
    start = loop.time()
    next_progress = start + 5.0
    stop_event = stop or asyncio.Event()
    try:
        with open(out, "wb") as fh:
            while not stop_event.is_set():
                remaining = None if duration_s is None else duration_s - (loop.time() - start)
                if remaining is not None and remaining <= 0:
                    break
                wait = 0.2 if remaining is None else min(0.2, remaining)
                chunk = await link.recv(wait)
                if chunk is not None:
                    now_us = int(clock() * 1e6)
                    for frame in parser.feed(chunk, now_us):
                        record_bytes = encode_record(frame.timestamp_us, frame.raw)
                        fh.write(record_bytes)
                        written += len(record_bytes)
                if progress is not None and loop.time() >= next_progress:
                    next_progress += 5.0
                    progress(f"recording: {parser.frames} frames, {written} bytes -> {out}")
                    fh.flush()
    finally:
        await link.close()
    return RecordResult(
        path=str(out),
        frames=parser.frames,
        bytes_written=written,
        bad_bytes=parser.bad_bytes + parser.pending_bytes,
        duration_s=loop.time() - start,
    )


def log_ready(what: str) -> Callable[[tuple[str, int]], None]:
    """An ``on_ready`` callback logging ``<what> on HOST:PORT`` (INFO, ``groundlink.record``)."""

    def ready(addr: tuple[str, int]) -> None:
        logging.getLogger("groundlink.record").info("%s on %s:%d", what, addr[0], addr[1])

    return ready
