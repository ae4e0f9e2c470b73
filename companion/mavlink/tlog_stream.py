"""Streaming tlog reader: chunks in, ``(timestamp_us, frame)`` out, exactly as pymavlink reads.

:func:`iter_tlog_chunks` is the one implementation behind
:func:`companion.mavlink.framing.iter_tlog_records`; it takes the file as an iterable of byte
chunks (e.g. 1 MiB reads) and keeps at most one chunk plus one partial record, so memory does
not grow with the file. It reproduces ``mavutil.mavlink_connection(FILE.tlog).recv_match()``
(``mavlogfile.pre_message`` + ``MAVLink.parse_char``, robust parsing; pymavlink
``mavutil.py``/``mavgen_python``) and adds two exact shortcuts for garbage, which a byte-by-byte
model would walk at ~2-8 MB/s:

* before any valid frame, a 16-byte ``[timestamp][8 bytes]`` block whose 8 bytes hold no magic
  byte (0xFD / 0xFE) is one BAD_DATA piece in pymavlink; runs of them are skipped with a regex
  search for the next magic byte;
* after a bad frame, pymavlink's ``scan_timestamp`` slides forward one byte at a time until the
  8 bytes read as a timestamp within three days of the last good one; the shortcut searches for
  the two high bytes such a timestamp must start with (``bytes.find``) and checks only there.

Pure: no I/O; the caller reads the file.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass
from typing import Final

from companion.mavlink.dialect import (
    HEADER_LEN_V1,
    HEADER_LEN_V2,
    IFLAG_SIGNED,
    MAGIC_V1,
    MAGIC_V2,
    SIGNATURE_LEN,
    frame_status,
)

__all__ = ["TIMESTAMP_LEN", "TlogReadStats", "iter_tlog_chunks"]

TIMESTAMP_LEN: Final = 8
"""Bytes of a tlog record's big-endian µs UNIX timestamp."""

THREE_DAYS_S: Final = 3 * 24 * 60 * 60
"""``mavlogfile.scan_timestamp``'s window around the last good timestamp."""
_TS: Final = struct.Struct(">Q")
_MAGIC_RE: Final = re.compile(b"[\xfd\xfe]")
_BLOCK: Final = TIMESTAMP_LEN + HEADER_LEN_V1 + 2
"""A garbage step of pymavlink's tlog reader: one timestamp + ``expected_length`` bytes."""


@dataclass
class TlogReadStats:
    """What the reader skipped (final once the generator is exhausted or closed).

    Attributes
    ----------
    good_bytes : int
        Bytes of the records of valid frames (timestamps included).
    bad_chunks : int
        BAD_DATA pieces pymavlink would report.
    truncated_bytes : int
        Bytes of an incomplete last record.
    bytes_read : int
        Bytes taken from the chunks so far.
    bytes_done : int
        Bytes of the file consumed, as of the last frame yielded (the progress figure).
    window_bytes_max : int
        Largest buffer held at once (one chunk + one partial record: the memory bound).
    """

    good_bytes: int = 0
    bad_chunks: int = 0
    truncated_bytes: int = 0
    bytes_read: int = 0
    bytes_done: int = 0
    window_bytes_max: int = 0


class _Window:
    """The unread tail of the file: ``data[pos:]`` plus whatever the chunks still hold."""

    __slots__ = ("chunks", "data", "eof", "n", "pos", "stats")

    def __init__(self, chunks: Iterator[bytes], stats: TlogReadStats) -> None:
        self.chunks = chunks
        self.stats = stats
        self.data = b""
        self.pos = 0
        self.n = 0
        self.eof = False

    def ensure(self, k: int) -> bool:
        """Make ``k`` bytes from ``pos`` available if the file has them; True when they are."""
        while self.pos + k > self.n:
            if self.eof:
                return False
            nxt = next(self.chunks, None)
            if nxt is None:
                self.eof = True
                return False
            if not nxt:
                continue
            self.stats.bytes_read += len(nxt)
            self.data = self.data[self.pos :] + nxt
            self.pos = 0
            self.n = len(self.data)
            if self.n > self.stats.window_bytes_max:
                self.stats.window_bytes_max = self.n
        return True


def _skip_garbage_blocks(w: _Window) -> tuple[int, int]:
    """Skip whole 16-byte garbage blocks at ``w.pos`` (pymavlink: one BAD_DATA each).

    Returns ``(blocks, last_timestamp_us)``; ``(0, 0)`` when the first block is not garbage.
    """
    data, pos = w.data, w.pos
    avail = (w.n - pos) // _BLOCK
    search = pos + TIMESTAMP_LEN
    blocks = avail
    while True:
        m = _MAGIC_RE.search(data, search)
        if m is None:
            break
        k, off = divmod(m.start() - pos, _BLOCK)
        if k >= avail:
            break
        if off >= TIMESTAMP_LEN:
            blocks = k
            break
        search = pos + k * _BLOCK + TIMESTAMP_LEN  # a magic in a timestamp: harmless
    if blocks == 0:
        return 0, 0
    (t_us,) = _TS.unpack_from(data, pos + (blocks - 1) * _BLOCK)
    w.pos = pos + blocks * _BLOCK
    return blocks, t_us


def _plausible(t_us: int, last_good_ts_s: float) -> bool:
    return abs(t_us * 1.0e-6 - last_good_ts_s) <= THREE_DAYS_S


def _scan_timestamp(w: _Window, last_good_ts_s: float) -> int:
    """``mavlogfile.scan_timestamp`` from the window ``[pos - 8, pos)``; returns the timestamp.

    Leaves ``w.pos`` just after the first plausible 8 bytes, or at the end of the file (then the
    timestamp is that of the file's last 8 bytes, as pymavlink's loop leaves it).
    """
    lo = max(0, int((last_good_ts_s - THREE_DAYS_S) * 1e6) - (1 << 24))
    hi = min((1 << 64) - 1, int((last_good_ts_s + THREE_DAYS_S) * 1e6) + (1 << 24))
    prefixes = [p.to_bytes(2, "big") for p in range(lo >> 48, (hi >> 48) + 1)]
    start = w.pos - TIMESTAMP_LEN
    while True:
        data, n = w.data, w.n
        best = -1
        for prefix in prefixes:
            c = data.find(prefix, start)
            while 0 <= c <= n - TIMESTAMP_LEN:
                if _plausible(_TS.unpack_from(data, c)[0], last_good_ts_s):
                    break
                c = data.find(prefix, c + 1)
            if 0 <= c <= n - TIMESTAMP_LEN and (best < 0 or c < best):
                best = c
        if best >= 0:
            w.pos = best + TIMESTAMP_LEN
            return int(_TS.unpack_from(data, best)[0])
        w.pos = n - TIMESTAMP_LEN  # keep the last 8 bytes (the final window)
        if not w.ensure(TIMESTAMP_LEN + 1):
            w.pos = w.n
            return int(_TS.unpack_from(w.data, w.n - TIMESTAMP_LEN)[0])
        start = w.pos


def iter_tlog_chunks(
    chunks: Iterable[bytes], stats: TlogReadStats | None = None
) -> Generator[tuple[int, bytes], None, None]:
    """Yield ``(timestamp_us, frame)`` for every valid frame of a tlog, exactly as pymavlink.

    A tlog record is an 8-byte big-endian µs UNIX timestamp followed by one frame. After each
    timestamp the reader takes as many bytes as the parser asks for; a rejected frame is dropped
    whole; after a bad frame a timestamp more than three days from the last good one is
    re-scanned (``scan_timestamp``); a short final read keeps the previous timestamp.

    Parameters
    ----------
    chunks : Iterable[bytes]
        The file, in pieces of any size (empty pieces are ignored).
    stats : TlogReadStats, optional
        Updated as records are read; complete when the generator ends or is closed.

    Yields
    ------
    tuple[int, bytes]
        The record's timestamp (µs since the UNIX epoch) and the frame.
    """
    st = stats if stats is not None else TlogReadStats()
    w = _Window(iter(chunks), st)
    buf = b""  # pymavlink's parser buffer (MAVLink.buf[buf_index:])
    reset_v1 = HEADER_LEN_V1 + 2
    expected = reset_v1  # MAVLink.expected_length
    ts_us = 0
    last_good_ts_s: float | None = None
    last_was_bad = False
    good_bytes = 0
    unpack_ts = _TS.unpack_from
    try:
        while True:
            # --- shortcut: garbage before any valid frame ----------------------------------
            if last_good_ts_s is None and not buf and expected == reset_v1 and w.ensure(_BLOCK):
                skipped, t_skip = _skip_garbage_blocks(w)
                if skipped:
                    st.bad_chunks += skipped
                    ts_us = t_skip
                    last_was_bad = True
                    continue
            # --- mavlogfile.pre_message: read the timestamp --------------------------------
            ts_read = 0
            if w.ensure(TIMESTAMP_LEN):
                (t_us,) = unpack_ts(w.data, w.pos)
                w.pos += TIMESTAMP_LEN
                ts_read = TIMESTAMP_LEN
                if (
                    last_was_bad
                    and last_good_ts_s is not None
                    and not _plausible(t_us, last_good_ts_s)
                ):
                    t_us = _scan_timestamp(w, last_good_ts_s)
                ts_us = t_us
            elif w.pos < w.n:
                w.pos = w.n  # a short read: pymavlink drops these bytes, keeps the old timestamp
            # --- fast path: empty parser buffer, whole frame present ----------------------
            if not buf and w.ensure(3):
                data, pos = w.data, w.pos
                magic = data[pos]
                if magic in (MAGIC_V2, MAGIC_V1):
                    if magic == MAGIC_V2:
                        length = data[pos + 1] + HEADER_LEN_V2 + 2
                        if data[pos + 2] & IFLAG_SIGNED:
                            length += SIGNATURE_LEN
                        reset = HEADER_LEN_V2 + 2
                    else:
                        length = data[pos + 1] + reset_v1
                        reset = reset_v1
                    if length >= expected and w.ensure(length):
                        data, pos = w.data, w.pos
                        frame = data[pos : pos + length]
                        w.pos = pos + length
                        expected = reset
                        if frame_status(frame) is None:
                            good_bytes += ts_read + length
                            last_good_ts_s = ts_us * 1.0e-6
                            last_was_bad = False
                            st.bytes_done = st.bytes_read - (w.n - w.pos)
                            yield ts_us, frame
                        else:
                            st.bad_chunks += 1
                            last_was_bad = True
                        continue
            # --- slow path: byte-exact model of mavfile.recv_msg + MAVLink.parse_char -------
            while True:
                need = expected - len(buf)
                if need <= 0:
                    need = 1
                w.ensure(need)
                s = w.data[w.pos : w.pos + need]
                w.pos += len(s)
                if s:
                    buf = buf + s if buf else s
                result, buf, expected = _parse_step(buf, expected)
                if result is None:
                    if not s:
                        return  # EOF: recv_match returns None
                    continue
                if isinstance(result, bytes):
                    good_bytes += ts_read + len(result)
                    last_good_ts_s = ts_us * 1.0e-6
                    last_was_bad = False
                    st.bytes_done = st.bytes_read - (w.n - w.pos)
                    yield ts_us, result
                else:
                    st.bad_chunks += 1
                    last_was_bad = True
                break
    finally:
        st.truncated_bytes = len(buf) + (w.n - w.pos)
        st.bytes_done = st.bytes_read
        st.good_bytes = good_bytes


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
            m = _MAGIC_RE.search(buf, 1)
            i = m.start() if m is not None else len(buf)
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
