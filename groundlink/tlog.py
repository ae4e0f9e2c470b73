"""Read and write tlogs: each record is an 8-byte big-endian µs UNIX timestamp + one MAVLink frame.

The reader is pure (bytes in, frames out) and reproduces *exactly* what pymavlink's
``mavutil.mavlink_connection(FILE.tlog)`` + ``recv_match()`` loop returns, including how it
resynchronises after bad bytes (it reads a timestamp, then as many bytes as its parser asks for,
and a rejected frame is dropped whole), so message counts always equal pymavlink's. The common case
(parser buffer empty, next frame complete) takes a fast path with one slice per frame and a
C-speed CRC; anything unusual goes through a byte-exact model of pymavlink's parser.

Bad input never raises: it is counted in :class:`TlogCounts` (``bad_bytes``, ``bad_chunks``,
``truncated_bytes``, ``timestamp_backsteps``).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Final, NamedTuple

from companion.mavlink.dialect import (
    HEADER_LEN_V1,
    HEADER_LEN_V2,
    IFLAG_SIGNED,
    MAGIC_V1,
    MAGIC_V2,
    SIGNATURE_LEN,
    frame_status,
    message_name,
)

TIMESTAMP_LEN: Final = 8
_THREE_DAYS_S: Final = 3 * 24 * 60 * 60
_TS: Final = struct.Struct(">Q")


class TlogError(ValueError):
    """A tlog could not be written (reading never raises on bad content)."""


class Frame(NamedTuple):
    """One valid MAVLink frame and where it came from.

    A ``NamedTuple`` rather than a dataclass: one is built per message on the replay hot path.
    """

    timestamp_us: int
    """The tlog record's timestamp (µs since the UNIX epoch); arrival time for live frames."""
    msgid: int
    sysid: int
    compid: int
    seq: int
    version: int
    """MAVLink wire version, 1 or 2."""
    raw: bytes
    """The whole frame: magic byte through CRC (and signature)."""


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

    @property
    def duration_s(self) -> float:
        """Span of the timestamps (max - min), 0 for an empty log."""
        if self.min_timestamp_us is None or self.max_timestamp_us is None:
            return 0.0
        return (self.max_timestamp_us - self.min_timestamp_us) / 1e6


def _header(frame: bytes) -> tuple[int, int, int, int, int]:
    """(msgid, sysid, compid, seq, version) of a complete frame."""
    if frame[0] == MAGIC_V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16), frame[5], frame[6], frame[4], 2
    return frame[5], frame[3], frame[4], frame[2], 1


def iter_tlog(data: bytes, counts: TlogCounts | None = None) -> Iterator[Frame]:
    """Yield the valid frames of a tlog, exactly as pymavlink's tlog reader would return them.

    Parameters
    ----------
    data
        The whole file.
    counts
        Updated in place as frames are read (pass one in to get the bad-byte figures).

    Yields
    ------
    Frame
        Each valid message, in file order.
    """
    c = counts if counts is not None else TlogCounts()
    n = len(data)
    pos = 0
    buf = b""  # pymavlink's parser buffer (MAVLink.buf[buf_index:])
    expected = HEADER_LEN_V1 + 2  # MAVLink.expected_length
    ts_us = 0
    ts_s = 0.0
    last_good_ts_s: float | None = None
    last_was_bad = False
    good_bytes = 0
    prev_ts: int | None = None
    unpack_ts = _TS.unpack_from
    try:
        while True:
            # --- mavlogfile.pre_message: read the timestamp --------------------------------
            ts_read = 0
            if pos + TIMESTAMP_LEN <= n:
                (t_us,) = unpack_ts(data, pos)
                pos += TIMESTAMP_LEN
                ts_read = TIMESTAMP_LEN
                if last_was_bad and last_good_ts_s is not None:
                    t_s = t_us * 1.0e-6
                    if abs(t_s - last_good_ts_s) > _THREE_DAYS_S:
                        # scan_timestamp: slide forward one byte at a time
                        tbuf = data[pos - TIMESTAMP_LEN : pos]
                        while True:
                            (t_us,) = _TS.unpack(tbuf)
                            if abs(t_us * 1.0e-6 - last_good_ts_s) <= _THREE_DAYS_S:
                                break
                            if pos >= n:
                                break
                            tbuf = tbuf[1:] + data[pos : pos + 1]
                            pos += 1
                ts_us = t_us
                ts_s = t_us * 1.0e-6
            elif pos < n:
                pos = n  # a short read: pymavlink drops these bytes and keeps the old timestamp
            # --- fast path: empty parser buffer, whole frame present ----------------------
            if not buf and pos + 3 <= n:
                magic = data[pos]
                if magic in (MAGIC_V2, MAGIC_V1):
                    if magic == MAGIC_V2:
                        length = data[pos + 1] + HEADER_LEN_V2 + 2
                        if data[pos + 2] & IFLAG_SIGNED:
                            length += SIGNATURE_LEN
                        reset = HEADER_LEN_V2 + 2
                    else:
                        length = data[pos + 1] + HEADER_LEN_V1 + 2
                        reset = HEADER_LEN_V1 + 2
                    if length >= expected and pos + length <= n:
                        frame = data[pos : pos + length]
                        pos += length
                        expected = reset
                        if frame_status(frame) is None:
                            good_bytes += ts_read + length
                            msgid, sysid, compid, seq, version = _header(frame)
                            _count_frame(c, msgid, version, ts_us, prev_ts)
                            prev_ts = ts_us
                            last_good_ts_s = ts_s
                            last_was_bad = False
                            yield Frame(ts_us, msgid, sysid, compid, seq, version, frame)
                        else:
                            c.bad_chunks += 1
                            last_was_bad = True
                        continue
            # --- slow path: byte-exact model of mavfile.recv_msg + MAVLink.parse_char -------
            while True:
                need = expected - len(buf)
                if need <= 0:
                    need = 1
                s = data[pos : pos + need]
                pos += len(s)
                if s:
                    buf = buf + s if buf else s
                result, buf, expected = _parse_step(buf, expected)
                if result is None:
                    if not s:
                        return  # EOF: recv_match returns None
                    continue
                if isinstance(result, bytes):
                    good_bytes += ts_read + len(result)
                    msgid, sysid, compid, seq, version = _header(result)
                    _count_frame(c, msgid, version, ts_us, prev_ts)
                    prev_ts = ts_us
                    last_good_ts_s = ts_s
                    last_was_bad = False
                    yield Frame(ts_us, msgid, sysid, compid, seq, version, result)
                else:
                    c.bad_chunks += 1
                    last_was_bad = True
                break
    finally:
        c.truncated_bytes = len(buf) + (n - pos)
        c.bad_bytes = n - good_bytes


class _Bad:
    """Marker for a BAD_DATA result of :func:`_parse_step`."""


_BAD: Final = _Bad()


def _parse_step(buf: bytes, expected: int) -> tuple[bytes | _Bad | None, bytes, int]:
    """One ``MAVLink.__parse_char_legacy`` call (robust parsing) on the parser buffer.

    Returns ``(result, buf, expected)`` where result is a valid frame, ``_BAD`` or ``None``.
    """
    if buf:
        first = buf[0]
        if first != MAGIC_V1 and first != MAGIC_V2:
            i = 1
            while i < len(buf) and buf[i] != MAGIC_V1 and buf[i] != MAGIC_V2:
                i += 1
            return _BAD, buf[i:], HEADER_LEN_V1 + 2
        header_len = HEADER_LEN_V2 if first == MAGIC_V2 else HEADER_LEN_V1
    else:
        header_len = HEADER_LEN_V1
    if len(buf) >= 3:
        magic, expected, incompat = buf[0], buf[1], buf[2]
        if magic == MAGIC_V2 and incompat & IFLAG_SIGNED:
            expected += SIGNATURE_LEN
        expected += header_len + 2
    if expected >= header_len + 2 and len(buf) >= expected:
        frame = buf[:expected]
        rest = buf[expected:]
        new_expected = header_len + 2
        if frame_status(frame) is None:
            return frame, rest, new_expected
        return _BAD, rest, new_expected
    return None, buf, expected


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

    Same rules as pymavlink's robust parser: a run of non-magic bytes is one bad chunk, a frame
    that fails its CRC is dropped whole. Pure: call :meth:`feed` with bytes and the arrival time.
    """

    def __init__(self) -> None:
        self._buf = b""
        self.bad_bytes = 0
        self.bad_chunks = 0
        self.frames = 0

    def feed(self, data: bytes, timestamp_us: int) -> list[Frame]:
        """Parse ``data`` (appended to any partial frame kept from earlier calls).

        Parameters
        ----------
        data
            New bytes.
        timestamp_us
            Arrival time stamped on the returned frames.
        """
        buf = self._buf + data if self._buf else data
        out: list[Frame] = []
        pos = 0
        n = len(buf)
        while pos < n:
            magic = buf[pos]
            if magic != MAGIC_V1 and magic != MAGIC_V2:
                start = pos
                pos += 1
                while pos < n and buf[pos] != MAGIC_V1 and buf[pos] != MAGIC_V2:
                    pos += 1
                self.bad_bytes += pos - start
                self.bad_chunks += 1
                continue
            if pos + 3 > n:
                break
            if magic == MAGIC_V2:
                length = buf[pos + 1] + HEADER_LEN_V2 + 2
                if buf[pos + 2] & IFLAG_SIGNED:
                    length += SIGNATURE_LEN
            else:
                length = buf[pos + 1] + HEADER_LEN_V1 + 2
            if pos + length > n:
                break
            frame = buf[pos : pos + length]
            pos += length
            if frame_status(frame) is None:
                msgid, sysid, compid, seq, version = _header(frame)
                out.append(Frame(timestamp_us, msgid, sysid, compid, seq, version, frame))
                self.frames += 1
            else:
                self.bad_bytes += length
                self.bad_chunks += 1
        self._buf = buf[pos:]
        return out

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame kept for the next :meth:`feed`."""
        return len(self._buf)
