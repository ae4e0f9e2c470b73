"""MAVLink message sources for the feature pipeline: tlog files and ALFA's ``mavlink-from.csv``.

Both yield ``(message, t_s)`` pairs for :class:`companion.features.pipeline.FeatureWindow`,
decoded with pymavlink's generated ArduPilot dialect (a superset of ``common``). Frames that do
not decode (bad CRC, unknown id, truncated) are skipped and counted in :class:`DecodeStats`.

* ``iter_tlog(data)``: a tlog is a sequence of records, an 8-byte big-endian microsecond UNIX
  timestamp followed by one MAVLink v1 or v2 frame.
* ``iter_alfa_mavlink_csv(path)``: ALFA's rosbag dump of ``/mavlink/from``: one row per frame with
  the header fields and the payload as little-endian uint64 words; the frame is rebuilt byte for
  byte and decoded, the time is the row's ``%time`` (nanoseconds).
"""

from __future__ import annotations

import csv
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.mavlink.dialect import mavlink2


@dataclass
class DecodeStats:
    """Counters of a decode run."""

    frames: int = 0
    decoded: int = 0
    bad: int = 0


def _parser() -> Any:
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    return mav


def iter_tlog(data: bytes, stats: DecodeStats | None = None) -> Iterator[tuple[Any, float]]:
    """Decode a tlog (bytes) into ``(message, t_s)``; ``t_s`` is the record's UNIX time in s."""
    st = stats if stats is not None else DecodeStats()
    mav = _parser()
    i = 0
    n = len(data)
    while i + 9 <= n:
        (t_us,) = struct.unpack_from(">Q", data, i)
        magic = data[i + 8]
        if magic == 0xFE and i + 10 <= n:
            flen = data[i + 9] + 8
        elif magic == 0xFD and i + 11 <= n:
            flen = data[i + 9] + 12 + (13 if data[i + 10] & 0x01 else 0)
        else:
            st.bad += 1
            i += 1
            continue
        frame = data[i + 8 : i + 8 + flen]
        st.frames += 1
        try:
            msgs = mav.parse_buffer(frame) or []
        except Exception:
            msgs = []
        good = [m for m in msgs if m.get_type() != "BAD_DATA"]
        if good:
            st.decoded += len(good)
            for m in good:
                yield m, t_us * 1e-6
            i += 8 + flen
        else:
            st.bad += 1
            i += 1


def iter_tlog_file(
    path: str | Path, stats: DecodeStats | None = None
) -> Iterator[tuple[Any, float]]:
    """:func:`iter_tlog` on a file."""
    yield from iter_tlog(Path(path).read_bytes(), stats)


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
    mav = _parser()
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
                msgs = mav.parse_buffer(frame) or []
            except Exception:
                st.bad += 1
                continue
            good = [m for m in msgs if m.get_type() != "BAD_DATA"]
            if not good:
                st.bad += 1
            for m in good:
                st.decoded += 1
                yield m, t_s
