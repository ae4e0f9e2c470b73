"""The one MAVLink framer: bytes in, whole v1/v2 frames out, recovering as pymavlink does.

Every reader of MAVLink bytes in the project cuts frames here: the companion's vehicle endpoint
(:mod:`companion.link.codec`), the ground link's live parser and tlog reader
(:mod:`groundlink.tlog`) and the feature pipeline's tlog / ALFA sources
(:mod:`companion.features.mavlink_sources`). Pure: bytes in, :class:`Frame` values out, counters.

Recovery rules (those of pymavlink's robust parser, ``MAVLink.parse_char``):

* a run of bytes that are not a magic byte (0xFE v1, 0xFD v2) is one bad chunk, skipped up to
  the next magic byte;
* at a magic byte the frame length comes from the header (v2: +13 when signed); a frame that
  fails its CRC, or a v2 frame with unknown incompatibility flags, is dropped *whole* (its
  length's worth of bytes) as one bad chunk;
* a frame whose id is not in the dialect cannot be CRC-checked and is passed on (pymavlink
  returns it as ``UNKNOWN_<id>``); callers that need known ids drop and count it.

:class:`Framer` serves live links. A *stream* (TCP, serial: ``datagram=False``) keeps an
incomplete frame until the next read completes it. A *datagram* (UDP: one read holds whole
frames) drops an incomplete tail and counts it in ``discarded_bytes`` instead of gluing it to the
next datagram, the only place where the rule differs from pymavlink's (which keeps one parser
buffer across datagrams). :func:`iter_tlog_records` reproduces, byte for byte, what
``mavutil.mavlink_connection(FILE.tlog).recv_match()`` returns from a tlog, whose reader asks its
parser for exactly as many bytes as it needs after each 8-byte timestamp.

Examples
--------
>>> from companion.mavlink.dialect import mavlink2
>>> mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
>>> hb = bytes(mav.heartbeat_encode(2, 3, 0, 0, 4).pack(mav))
>>> f = Framer()
>>> f.feed(b"junk" + hb[:5]), f.pending_bytes
([], 5)
>>> [(x.msgid, x.sysid, x.version) for x in f.feed(hb[5:] + hb, 1_000)]
[(0, 1, 2), (0, 1, 2)]
>>> f.bad_chunks, f.garbage_bytes
(1, 4)
>>> f.feed(hb[:7], datagram=True), f.discarded_bytes
([], 7)
"""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple

from companion.mavlink.dialect import (
    HEADER_LEN_V1,
    HEADER_LEN_V2,
    IFLAG_SIGNED,
    MAGIC_V1,
    MAGIC_V2,
    SIGNATURE_LEN,
    frame_status,
)
from companion.mavlink.tlog_stream import TIMESTAMP_LEN, TlogReadStats, iter_tlog_chunks

__all__ = [
    "TIMESTAMP_LEN",
    "Frame",
    "Framer",
    "TlogReadStats",
    "frame_header",
    "iter_tlog_records",
]


class Frame(NamedTuple):
    """One valid MAVLink frame and when it arrived.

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


def frame_header(frame: bytes) -> tuple[int, int, int, int, int]:
    """``(msgid, sysid, compid, seq, version)`` of a complete frame."""
    if frame[0] == MAGIC_V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16), frame[5], frame[6], frame[4], 2
    return frame[5], frame[3], frame[4], frame[2], 1


class Framer:
    """Cut live bytes (datagrams or a stream) into valid frames, with pymavlink's recovery.

    Attributes
    ----------
    frames : int
        Valid frames returned.
    bad_chunks : int
        Garbage runs plus rejected frames (what pymavlink reports as BAD_DATA).
    bad_frames : int
        Frames rejected whole (CRC, incompatibility flags).
    garbage_bytes : int
        Bytes of non-magic runs.
    bad_frame_bytes : int
        Bytes of frames rejected whole (CRC, incompatibility flags).
    discarded_bytes : int
        Incomplete tails dropped (datagram mode, :meth:`reset`).
    """

    __slots__ = (
        "_buf",
        "bad_chunks",
        "bad_frame_bytes",
        "bad_frames",
        "discarded_bytes",
        "frames",
        "garbage_bytes",
    )

    def __init__(self) -> None:
        self._buf = b""
        self.frames = 0
        self.bad_chunks = 0
        self.bad_frames = 0
        self.garbage_bytes = 0
        self.bad_frame_bytes = 0
        self.discarded_bytes = 0

    @property
    def bad_bytes(self) -> int:
        """Every byte not returned in a valid frame (garbage, rejected frames, discarded tails)."""
        return self.garbage_bytes + self.bad_frame_bytes + self.discarded_bytes

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame kept for the next :meth:`feed` (stream mode)."""
        return len(self._buf)

    def reset(self) -> int:
        """Forget a partial frame (the stream reconnected); returns the bytes dropped."""
        dropped = len(self._buf)
        self.discarded_bytes += dropped
        self._buf = b""
        return dropped

    def feed(self, data: bytes, timestamp_us: int = 0, *, datagram: bool = False) -> list[Frame]:
        """The valid frames completed by ``data``.

        Parameters
        ----------
        data : bytes
            New bytes: one datagram, or the next chunk of a stream.
        timestamp_us : int
            Arrival time stamped on the returned frames (any clock; µs).
        datagram : bool
            True when ``data`` holds whole frames: an incomplete tail is dropped and counted in
            ``discarded_bytes`` instead of being kept for the next call (as is a partial frame
            left by an earlier stream-mode call).

        Returns
        -------
        list[Frame]
            Whole frames (``raw``: magic byte through CRC and signature) that passed the CRC
            check, or whose id the dialect does not know.
        """
        if datagram and self._buf:  # a stream's partial frame cannot continue in a datagram
            self.reset()
        buf = self._buf + data if self._buf else data
        out: list[Frame] = []
        ts = timestamp_us
        pos = 0
        n = len(buf)
        while pos < n:
            magic = buf[pos]
            if magic != MAGIC_V1 and magic != MAGIC_V2:
                start = pos
                pos += 1
                while pos < n and buf[pos] != MAGIC_V1 and buf[pos] != MAGIC_V2:
                    pos += 1
                self.garbage_bytes += pos - start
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
                if magic == MAGIC_V2:
                    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
                    out.append(Frame(ts, msgid, frame[5], frame[6], frame[4], 2, frame))
                else:
                    out.append(
                        Frame(timestamp_us, frame[5], frame[3], frame[4], frame[2], 1, frame)
                    )
                self.frames += 1
            else:
                self.bad_frame_bytes += length
                self.bad_frames += 1
                self.bad_chunks += 1
        rest = buf[pos:]
        if datagram:
            self.discarded_bytes += len(rest)
            rest = b""
        self._buf = rest
        return out


def iter_tlog_records(
    data: bytes, stats: TlogReadStats | None = None
) -> Generator[tuple[int, bytes], None, None]:
    """Yield ``(timestamp_us, frame)`` for every valid frame of a whole tlog, as pymavlink.

    :func:`companion.mavlink.tlog_stream.iter_tlog_chunks` on one chunk (see there for the
    rules); read a big file in chunks with that function instead.
    """
    return iter_tlog_chunks((data,), stats)
