"""MAVLink message sources for the feature pipeline: tlog files and ALFA's ``mavlink-from.csv``.

Both yield ``(message, t_s)`` pairs for :class:`companion.features.window.FeatureWindow`.
Frames are cut by the project's one framer (:mod:`companion.mavlink.framing`, pymavlink's
recovery rules) and decoded with the one dialect (:mod:`companion.mavlink.dialect`). Pieces that
do not decode (garbage, bad CRC, truncated) are skipped and counted in :class:`DecodeStats`.

* ``iter_tlog(data)``: a tlog is a sequence of records, an 8-byte big-endian microsecond UNIX
  timestamp followed by one MAVLink v1 or v2 frame; read exactly as pymavlink's tlog reader.
* ``iter_alfa_mavlink_csv(path)``: ALFA's rosbag dump of ``/mavlink/from``: one row per frame with
  the header fields and the payload as little-endian uint64 words; the frame is rebuilt byte for
  byte and decoded, the time is the row's ``%time`` (nanoseconds).
"""

from __future__ import annotations

import csv
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.mavlink.dialect import decode_frame
from companion.mavlink.framing import Framer, TlogReadStats
from companion.mavlink.tlog_stream import iter_tlog_chunks


@dataclass
class DecodeStats:
    """Counters of a decode run.

    Attributes
    ----------
    frames : int
        Pieces looked at: valid frames plus bad pieces.
    decoded : int
        Messages yielded.
    bad : int
        Pieces dropped (tlog: BAD_DATA chunks as pymavlink counts them; CSV: rows).
    """

    frames: int = 0
    decoded: int = 0
    bad: int = 0


CHUNK_BYTES = 1 << 20
"""Read size of :func:`iter_tlog_file` (1 MiB)."""


def iter_tlog(data: bytes, stats: DecodeStats | None = None) -> Iterator[tuple[Any, float]]:
    """Decode a tlog (bytes) into ``(message, t_s)``; ``t_s`` is the record's UNIX time in s."""
    return iter_tlog_stream((data,), stats)


def iter_tlog_stream(
    chunks: Iterable[bytes], stats: DecodeStats | None = None
) -> Iterator[tuple[Any, float]]:
    """:func:`iter_tlog` on a tlog read in chunks of any size (constant memory:
    :func:`companion.mavlink.tlog_stream.iter_tlog_chunks`); the same messages and counts."""
    st = stats if stats is not None else DecodeStats()
    read = TlogReadStats()
    records = iter_tlog_chunks(chunks, read)
    try:
        for t_us, frame in records:
            st.frames += 1
            st.decoded += 1
            yield decode_frame(frame), t_us * 1e-6
    finally:
        records.close()
        st.frames += read.bad_chunks
        st.bad += read.bad_chunks


def iter_tlog_file(
    path: str | Path, stats: DecodeStats | None = None
) -> Iterator[tuple[Any, float]]:
    """:func:`iter_tlog` on a file, read :data:`CHUNK_BYTES` at a time (streamed: memory does
    not grow with the file)."""
    yield from iter_tlog_stream(_file_chunks(Path(path), CHUNK_BYTES), stats)


def _file_chunks(path: Path, chunk_bytes: int) -> Iterator[bytes]:
    with path.open("rb") as f:
        while chunk := f.read(chunk_bytes):
            yield chunk


_ALFA_COLS = (
    "field.magic",
    "field.len",
    "field.incompat_flags",
    "field.compat_flags",
    "field.seq",
    "field.sysid",
    "field.compid",
    "field.msgid",
    "field.checksum",
)


def alfa_frame_bytes(header: list[str], row: list[str]) -> bytes:
    """Rebuild the wire frame of one ``mavlink-from.csv`` row (mavros ``mavlink_msgs/Mavlink``).

    The CSV header names only as many ``field.payload64N`` columns as its first row had; longer
    frames carry more words in extra trailing cells, so every cell from the first payload column
    on is a payload word.
    """
    col = {name: header.index(name) for name in _ALFA_COLS}
    magic, length, inc, comp, seq, sysid, compid, msgid, checksum = (
        int(row[col[name]]) for name in _ALFA_COLS
    )
    first = header.index("field.payload640")
    words = [int(v) for v in row[first:] if v != ""]
    payload = b"".join(struct.pack("<Q", w) for w in words)[:length].ljust(length, b"\0")
    crc = struct.pack("<H", checksum)
    if magic == 0xFE:
        return bytes([0xFE, length, seq, sysid, compid, msgid & 0xFF]) + payload + crc
    head = bytes([0xFD, length, inc, comp, seq, sysid, compid]) + struct.pack("<I", msgid)[:3]
    return head + payload + crc


def iter_alfa_mavlink_csv(
    path: str | Path, stats: DecodeStats | None = None
) -> Iterator[tuple[Any, float]]:
    """Decode ALFA's ``*-mavlink-from.csv`` into ``(message, t_s)`` (``t_s``: UNIX seconds)."""
    st = stats if stats is not None else DecodeStats()
    framer = Framer()
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or "field.payload640" not in header or "%time" not in header:
            raise ValueError(f"{path}: not a mavlink-from CSV (no %time/field.payload640 header)")
        tcol = header.index("%time")
        for row in reader:
            st.frames += 1
            try:
                frame = alfa_frame_bytes(header, row)
                t_s = int(row[tcol]) * 1e-9
            except (ValueError, IndexError, struct.error):
                st.bad += 1
                continue
            good = framer.feed(frame, datagram=True)  # one row holds one whole frame
            if not good:
                st.bad += 1
            for f in good:
                st.decoded += 1
                yield decode_frame(f.raw), t_s
