"""Read and write tlogs: each record is an 8-byte big-endian µs UNIX timestamp + one MAVLink frame.

The reader is pure (bytes in, frames out). Frames are cut by the project's one framer,
:mod:`companion.mavlink.framing`, which reproduces *exactly* what pymavlink's
``mavutil.mavlink_connection(FILE.tlog)`` + ``recv_match()`` loop returns, including how it
resynchronises after bad bytes, so message counts always equal pymavlink's. This module adds the
per-type counts and timestamps of a replay (:class:`TlogCounts`) and the live-stream wrapper
(:class:`StreamParser`).

Bad input never raises: it is counted in :class:`TlogCounts` (``bad_bytes``, ``bad_chunks``,
``truncated_bytes``, ``timestamp_backsteps``).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Final

from companion.mavlink.dialect import message_name
from companion.mavlink.framing import (
    TIMESTAMP_LEN,
    Frame,
    Framer,
    TlogReadStats,
)
from companion.mavlink.framing import frame_header as _header
from companion.mavlink.tlog_stream import iter_tlog_chunks

__all__ = [
    "TIMESTAMP_LEN",
    "Frame",
    "StreamParser",
    "TlogCounts",
    "TlogError",
    "TlogSummary",
    "encode_record",
    "iter_tlog",
    "iter_tlog_stream",
    "read_tlog",
]

_TS: Final = struct.Struct(">Q")


class TlogError(ValueError):
    """A tlog could not be written (reading never raises on bad content)."""


@dataclass
class TlogCounts:
    """Running counts kept while reading (mutable accumulator; see :meth:`frozen`)."""

    total: int = 0
    by_type: dict[str, int] = field(default_factory=dict)
    bad_bytes: int = 0
    bad_chunks: int = 0
    truncated_bytes: int = 0
    timestamp_backsteps: int = 0
    v1_frames: int = 0
    v2_frames: int = 0
    first_timestamp_us: int | None = None
    last_timestamp_us: int | None = None
    min_timestamp_us: int | None = None
    max_timestamp_us: int | None = None
    bytes_read: int = 0
    """File bytes consumed (live while reading: the progress figure; all of them at the end)."""
    window_bytes_max: int = 0
    """Largest buffer the reader held (one chunk + one partial record)."""

    def frozen(self) -> TlogSummary:
        """An immutable copy."""
        return TlogSummary(
            total=self.total,
            by_type=tuple(sorted(self.by_type.items(), key=lambda kv: (-kv[1], kv[0]))),
            bad_bytes=self.bad_bytes,
            bad_chunks=self.bad_chunks,
            truncated_bytes=self.truncated_bytes,
            timestamp_backsteps=self.timestamp_backsteps,
            v1_frames=self.v1_frames,
            v2_frames=self.v2_frames,
            first_timestamp_us=self.first_timestamp_us,
            last_timestamp_us=self.last_timestamp_us,
            min_timestamp_us=self.min_timestamp_us,
            max_timestamp_us=self.max_timestamp_us,
            bytes_read=self.bytes_read,
        )


@dataclass(frozen=True)
class TlogSummary:
    """What a tlog held.

    Attributes
    ----------
    total
        Valid messages (what pymavlink returns, BAD_DATA excluded).
    by_type
        ``(name, count)`` pairs, most frequent first.
    bad_bytes
        File bytes not part of a valid message's record (bad frames, garbage, skipped timestamps,
        a truncated tail).
    bad_chunks
        How many BAD_DATA pieces pymavlink would report.
    truncated_bytes
        Bytes of an incomplete last record (included in ``bad_bytes``).
    timestamp_backsteps
        Messages whose timestamp is earlier than the previous message's.
    """

    total: int
    by_type: tuple[tuple[str, int], ...]
    bad_bytes: int
    bad_chunks: int
    truncated_bytes: int
    timestamp_backsteps: int
    v1_frames: int
    v2_frames: int
    first_timestamp_us: int | None
    last_timestamp_us: int | None
    min_timestamp_us: int | None
    max_timestamp_us: int | None
    bytes_read: int = 0

    @property
    def known_total(self) -> int:
        """Valid messages whose id the dialect knows (CRC-checked; ``UNKNOWN_<id>`` excluded).

        pymavlink passes a frame of an unknown id on without a CRC check, so random bytes yield
        a few ``UNKNOWN_`` "messages"; a file where this is 0 holds no tlog frames.
        """
        return sum(n for name, n in self.by_type if not name.startswith("UNKNOWN_"))

    @property
    def duration_s(self) -> float:
        """Span of the timestamps (max - min), 0 for an empty log."""
        if self.min_timestamp_us is None or self.max_timestamp_us is None:
            return 0.0
        return (self.max_timestamp_us - self.min_timestamp_us) / 1e6


def iter_tlog(data: bytes, counts: TlogCounts | None = None) -> Iterator[Frame]:
    """Yield the valid frames of a whole tlog held in memory (see :func:`iter_tlog_stream`)."""
    return iter_tlog_stream((data,), counts)


def iter_tlog_stream(chunks: Iterable[bytes], counts: TlogCounts | None = None) -> Iterator[Frame]:
    """Yield the valid frames of a tlog read in chunks, exactly as pymavlink's tlog reader would.

    Memory stays at one chunk plus one partial record whatever the file's size
    (:func:`companion.mavlink.tlog_stream.iter_tlog_chunks`).

    Parameters
    ----------
    chunks
        The file in pieces of any size (e.g. :class:`groundlink.tlog_file.TlogFile`).
    counts
        Updated in place as frames are read (pass one in to get the bad-byte figures);
        ``bytes_read`` is kept current before each frame is yielded.

    Yields
    ------
    Frame
        Each valid message, in file order.
    """
    c = counts if counts is not None else TlogCounts()
    st = TlogReadStats()
    records = iter_tlog_chunks(chunks, st)
    prev_ts: int | None = None
    try:
        for ts_us, frame in records:
            msgid, sysid, compid, seq, version = _header(frame)
            _count_frame(c, msgid, version, ts_us, prev_ts)
            prev_ts = ts_us
            c.bytes_read = st.bytes_done
            yield Frame(ts_us, msgid, sysid, compid, seq, version, frame)
    finally:
        records.close()
        c.bad_chunks += st.bad_chunks
        c.truncated_bytes = st.truncated_bytes
        c.bytes_read = st.bytes_read
        c.window_bytes_max = st.window_bytes_max
        c.bad_bytes = st.bytes_read - st.good_bytes


def _count_frame(c: TlogCounts, msgid: int, version: int, ts_us: int, prev_ts: int | None) -> None:
    """Count one valid frame read at ``ts_us`` (``prev_ts``: the previous valid one's)."""
    if version == 2:
        c.v2_frames += 1
    else:
        c.v1_frames += 1
    name = message_name(msgid)
    c.by_type[name] = c.by_type.get(name, 0) + 1
    c.total += 1
    if prev_ts is not None and ts_us < prev_ts:
        c.timestamp_backsteps += 1
    _note_ts(c, ts_us)


def _note_ts(c: TlogCounts, ts_us: int) -> None:
    if c.first_timestamp_us is None:
        c.first_timestamp_us = ts_us
    c.last_timestamp_us = ts_us
    if c.min_timestamp_us is None or ts_us < c.min_timestamp_us:
        c.min_timestamp_us = ts_us
    if c.max_timestamp_us is None or ts_us > c.max_timestamp_us:
        c.max_timestamp_us = ts_us


def read_tlog(data: bytes) -> tuple[list[Frame], TlogSummary]:
    """All valid frames of a tlog and its summary."""
    counts = TlogCounts()
    frames = list(iter_tlog(data, counts))
    return frames, counts.frozen()


def encode_record(timestamp_us: int, frame: bytes) -> bytes:
    """One tlog record: the 8-byte big-endian µs timestamp followed by the frame.

    Raises
    ------
    TlogError
        If the timestamp does not fit in 64 unsigned bits.
    """
    if not 0 <= timestamp_us < 1 << 64:
        raise TlogError(f"timestamp out of range: {timestamp_us}")
    return _TS.pack(timestamp_us) + frame


class StreamParser:
    """Split a live byte stream (UDP datagrams, a TCP stream) into valid frames.

    A :class:`companion.mavlink.framing.Framer` in stream mode (pymavlink's robust-parser rules:
    a run of non-magic bytes is one bad chunk, a frame that fails its CRC is dropped whole) that
    stamps each frame with its arrival time. Pure: call :meth:`feed` with bytes and the time.
    """

    def __init__(self) -> None:
        self._framer = Framer()

    @property
    def bad_bytes(self) -> int:
        """Bytes skipped (garbage and rejected frames)."""
        return self._framer.bad_bytes

    @property
    def bad_chunks(self) -> int:
        """BAD_DATA pieces (garbage runs and rejected frames)."""
        return self._framer.bad_chunks

    @property
    def frames(self) -> int:
        """Valid frames returned so far."""
        return self._framer.frames

    def feed(self, data: bytes, timestamp_us: int) -> list[Frame]:
        """Parse ``data`` (appended to any partial frame kept from earlier calls).

        Parameters
        ----------
        data
            New bytes.
        timestamp_us
            Arrival time stamped on the returned frames.
        """
        return self._framer.feed(data, timestamp_us)

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame kept for the next :meth:`feed`."""
        return self._framer.pending_bytes
