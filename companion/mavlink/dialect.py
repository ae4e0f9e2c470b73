"""The one MAVLink dialect of the project, its message-id tables, and fast frame checks/decoding.

Dialect: pymavlink's generated ``all`` MAVLink 2 module (every dialect pymavlink ships,
``common`` and ``ardupilotmega`` included), the dialect ``mavutil`` loads by default, imported
directly as :data:`mavlink2` (also :data:`dialect`). Importing the v20 module needs no
``MAVLINK20`` environment variable, and nothing here writes the environment. Every package
(``companion``, ``groundlink``, ``sitl_mock``, ``tools``) encodes and decodes with it.

On top of the dialect, for the hot paths (tlog replay, the ground link):

pymavlink's own parser checks every frame's CRC byte by byte in pure Python (unless the optional
``fastcrc`` wheel is installed) and builds a message object for every frame. The ground link only
needs the *type* of most frames, and full field values for a handful of types, so this module
splits the two:

* :func:`frame_status` decides whether a complete frame is a valid message, exactly as
  ``MAVLink.decode`` would (unknown ids are valid ``UNKNOWN_<id>`` messages, like pymavlink);
  the CRC-16/MCRF4XX runs in C through :func:`binascii.crc_hqx` on bit-reversed bytes;
* :func:`decode_frame` builds the very same pymavlink message object ``MAVLink.decode`` builds,
  without checking the CRC a second time.

Everything here is pure: bytes in, values out.
"""

from __future__ import annotations

import struct
from binascii import crc_hqx
from collections.abc import Callable
from typing import Any, Final

# ``all``: the dialect pymavlink's ``mavutil`` loads by default (2.4.x), so frame validity and
# message counts are exactly what pymavlink's own readers find.
from pymavlink.dialects.v20 import all as mavlink2

dialect = mavlink2
"""The dialect module (same object as :data:`mavlink2`)."""

__all__ = [
    "CRC_EXTRA",
    "HEADER_LEN_V1",
    "HEADER_LEN_V2",
    "IFLAG_SIGNED",
    "MAGIC_V1",
    "MAGIC_V2",
    "MESSAGE_IDS",
    "MESSAGE_NAMES",
    "MESSAGE_TYPES",
    "SIGNATURE_LEN",
    "MavCodecError",
    "crc_mcrf4xx",
    "decode_frame",
    "dialect",
    "frame_status",
    "mavlink2",
    "message_name",
]

MAGIC_V1: Final = 0xFE
MAGIC_V2: Final = 0xFD
HEADER_LEN_V1: Final = 6
HEADER_LEN_V2: Final = 10
SIGNATURE_LEN: Final = 13
IFLAG_SIGNED: Final = 0x01

_REV8: Final = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))
_REV16: Final = tuple(int(f"{i:016b}"[::-1], 2) for i in range(1 << 16))

MessageType = Any
"""A pymavlink generated message class (untyped upstream)."""

MESSAGE_TYPES: Final[dict[int, MessageType]] = dict(mavlink2.mavlink_map)
"""Message id -> pymavlink message class, for the ``all`` dialect (every dialect pymavlink ships,
``ardupilotmega`` and ``common`` included), the dialect ``mavutil`` uses by default."""

CRC_EXTRA: Final[dict[int, int]] = {mid: int(t.crc_extra) for mid, t in MESSAGE_TYPES.items()}
MESSAGE_NAMES: Final[dict[int, str]] = {mid: str(t.msgname) for mid, t in MESSAGE_TYPES.items()}
MESSAGE_IDS: Final[dict[str, int]] = {name: mid for mid, name in MESSAGE_NAMES.items()}


class MavCodecError(ValueError):
    """A frame could not be decoded."""


def crc_mcrf4xx(data: bytes, crc: int = 0xFFFF) -> int:
    """The MAVLink X.25 checksum (CRC-16/MCRF4XX) of ``data``, computed in C.

    CRC-16/MCRF4XX is the bit-reflected form of the CCITT polynomial ``crc_hqx`` implements, so it
    equals the reflected ``crc_hqx`` of the bit-reversed bytes with a reflected initial value.

    Parameters
    ----------
    data
        The bytes to check.
    crc
        The running checksum (``0xFFFF`` to start).
    """
    return _REV16[crc_hqx(data.translate(_REV8), _REV16[crc])]


def message_name(msgid: int) -> str:
    """The message type name pymavlink gives id ``msgid`` (``UNKNOWN_<id>`` if not in the XML)."""
    name = MESSAGE_NAMES.get(msgid)
    return name if name is not None else f"UNKNOWN_{msgid}"


def frame_status(frame: bytes) -> str | None:
    """Why ``frame`` would be BAD_DATA for pymavlink, or ``None`` when it decodes.

    ``frame`` must be one complete frame as the parser cut it (length from the header).

    Parameters
    ----------
    frame
        Magic byte through CRC (and signature, when signed).

    Returns
    -------
    str or None
        A short reason, or ``None`` for a valid (possibly ``UNKNOWN_<id>``) message.
    """
    magic = frame[0]
    if magic == MAGIC_V2:
        incompat = frame[2]
        if incompat & ~IFLAG_SIGNED:
            return "invalid incompat_flags"
        msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        end = len(frame) - (SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0) - 2
    else:
        msgid = frame[5]
        end = len(frame) - 2
    extra = CRC_EXTRA.get(msgid)
    if extra is None:
        return None  # pymavlink returns MAVLink_unknown without checking the CRC
    crc = crc_mcrf4xx(frame[1:end])
    crc = crc_mcrf4xx(bytes((extra,)), crc)
    if crc != frame[end] | (frame[end + 1] << 8):
        return "invalid CRC"
    return None


def _make_decoder(msgtype: MessageType) -> Callable[[bytes, int, int], Any]:
    """A function (payload, start, end) -> field tuple in declaration order, like ``decode``."""
    unpacker: struct.Struct = msgtype.unpacker
    csize = unpacker.size
    order_map: list[int] = list(msgtype.orders)
    len_map: list[int] = list(msgtype.lengths)
    no_arrays = sum(len_map) == len(len_map)
    fmt = str(unpacker.format)
    has_bytes = "s" in fmt or "c" in fmt
    slices: list[tuple[int, int]] = []
    for order in order_map:
        tip = sum(len_map[:order])
        slices.append((tip, len_map[order]))

    def decode(frame: bytes, start: int, end: int) -> Any:
        mbuf = frame[start:end]
        if len(mbuf) < csize:
            mbuf = mbuf + bytes(csize - len(mbuf))
        elif len(mbuf) > csize:
            mbuf = mbuf[:csize]
        t = unpacker.unpack(mbuf)
        if no_arrays:
            tlist: list[Any] = [t[o] for o in order_map]
        else:
            tlist = []
            for tip, length in slices:
                field = t[tip]
                if length == 1 or isinstance(field, bytes):
                    tlist.append(field)
                else:
                    tlist.append(list(t[tip : tip + length]))
        if has_bytes:
            for i, elem in enumerate(tlist):
                if isinstance(elem, bytes):
                    tlist[i] = elem.rstrip(b"\x00")
        return tlist

    return decode


_DECODERS: dict[int, Callable[[bytes, int, int], Any]] = {}


def decode_frame(frame: bytes) -> Any:
    """Decode one valid frame into the pymavlink message object ``MAVLink.decode`` would build.

    The CRC is not checked again (use :func:`frame_status` first).

    Parameters
    ----------
    frame
        One complete, valid frame.

    Returns
    -------
    pymavlink.dialects.v20.all.MAVLink_message
        The message (``MAVLink_unknown`` for ids not in the dialect).

    Raises
    ------
    MavCodecError
        If the frame is too short to be a frame.
    """
    if len(frame) < HEADER_LEN_V1 + 2:
        raise MavCodecError(f"frame too short ({len(frame)} bytes)")
    if frame[0] == MAGIC_V2:
        if len(frame) < HEADER_LEN_V2 + 2:
            raise MavCodecError(f"frame too short ({len(frame)} bytes)")
        incompat, compat, seq, sysid, compid = frame[2], frame[3], frame[4], frame[5], frame[6]
        msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        sig_len = SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0
        start = HEADER_LEN_V2
    else:
        incompat = compat = 0
        seq, sysid, compid, msgid = frame[2], frame[3], frame[4], frame[5]
        sig_len = 0
        start = HEADER_LEN_V1
    end = len(frame) - 2 - sig_len
    msgtype = MESSAGE_TYPES.get(msgid)
    if msgtype is None:
        return mavlink2.MAVLink_unknown(msgid, bytearray(frame))
    decoder = _DECODERS.get(msgid)
    if decoder is None:
        decoder = _DECODERS[msgid] = _make_decoder(msgtype)
    msg = msgtype(*decoder(frame, start, end))
    msg._signed = False
    msg._msgbuf = bytearray(frame)
    msg._payload = msg._msgbuf[6:end]
    msg._crc = frame[end] | (frame[end + 1] << 8)
    msg._header = mavlink2.MAVLink_header(msgid, incompat, compat, frame[1], seq, sysid, compid)
    return msg
