"""The one framer against pymavlink's own parser: garbage, split reads, v1/v2/signed mixed."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.mavlink.dialect import mavlink2
from companion.mavlink.framing import Framer, frame_header


def _frames() -> list[bytes]:
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
    signer = mavlink2.MAVLink(None, srcSystem=4, srcComponent=1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    signer.signing.timestamp = 1
    msgs = [
        mav.heartbeat_encode(2, 3, 0, 0, 4),
        mav.battery_status_encode(0, 0, 0, 2500, [12000] * 10, -1, -1, -1, 55),
        mav.attitude_encode(10, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
        mav.statustext_encode(6, b"hello"),
    ]
    out = [bytes(m.pack(mav)) for m in msgs]
    out += [bytes(m.pack(mav, force_mavlink1=True)) for m in msgs[:3]]
    out += [bytes(mavlink2.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(signer))]
    return out


FRAMES = _frames()


def _pymavlink(data: bytes, pieces: list[int]) -> list[bytes]:
    """Frames pymavlink's robust parser returns when fed ``data`` in ``pieces``."""
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    out: list[bytes] = []
    pos = 0
    for size in [*pieces, len(data)]:
        m = mav.parse_char(data[pos : pos + size])
        pos += size
        while m is not None:
            if m.get_type() != "BAD_DATA":
                out.append(bytes(m.get_msgbuf()))
            m = mav.parse_char(b"")
        if pos >= len(data):
            break
    return out


def _ours(data: bytes, pieces: list[int]) -> tuple[list[bytes], Framer]:
    f = Framer()
    out: list[bytes] = []
    pos = 0
    for size in [*pieces, len(data)]:
        out += [x.raw for x in f.feed(data[pos : pos + size])]
        pos += size
        if pos >= len(data):
            break
    return out, f


def _corrupt(rng: random.Random, frame: bytes) -> bytes:
    b = bytearray(frame)
    b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    return bytes(b)


pieces_st = st.lists(st.integers(min_value=1, max_value=64), max_size=200)


@settings(max_examples=300, deadline=None)
@given(st.integers(min_value=0, max_value=2**32), pieces_st)
def test_stream_equals_pymavlink_on_mixed_traffic(seed: int, pieces: list[int]) -> None:
    rng = random.Random(seed)
    data = bytearray()
    for _ in range(rng.randint(0, 25)):
        kind = rng.random()
        frame = rng.choice(FRAMES)
        if kind < 0.5:
            data += frame
        elif kind < 0.65:
            data += _corrupt(rng, frame)
        elif kind < 0.8:
            data += frame[: rng.randrange(len(frame))]  # truncated
        else:
            data += bytes(
                rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(rng.randint(1, 20))
            )
    ours, _ = _ours(bytes(data), pieces)
    assert ours == _pymavlink(bytes(data), pieces)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=600))
def test_garbage_byte_by_byte_equals_pymavlink(garbage: bytes) -> None:
    data = garbage + FRAMES[1] + garbage[::-1] + FRAMES[5]
    ones = [1] * len(data)
    assert _ours(data, ones)[0] == _pymavlink(data, ones)


def test_split_reads_reassemble_every_frame_and_header_is_right() -> None:
    data = b"".join(FRAMES * 3)
    for size in (1, 2, 3, 7, 64, len(data)):
        ours, f = _ours(data, [size] * (len(data) // size + 1))
        assert ours == FRAMES * 3
        assert f.bad_bytes == 0 and f.pending_bytes == 0
    v1 = Framer().feed(FRAMES[5])[0]
    assert (v1.version, v1.sysid, v1.compid, v1.msgid) == (1, 3, 1, 147)
    assert frame_header(FRAMES[7])[4] == 2 and Framer().feed(FRAMES[7])[0].raw == FRAMES[7]


def test_counts_name_what_was_dropped() -> None:
    f = Framer()
    bad = bytearray(FRAMES[0])
    bad[-1] ^= 0xFF
    got = f.feed(b"xyz" + bytes(bad) + FRAMES[2] + FRAMES[3][:6])
    assert [g.raw for g in got] == [FRAMES[2]]
    assert (f.garbage_bytes, f.bad_frames, f.bad_frame_bytes, f.bad_chunks) == (3, 1, len(bad), 2)
    assert f.pending_bytes == 6
    assert f.reset() == 6 and f.discarded_bytes == 6
    assert f.bad_bytes == 3 + len(bad) + 6


def test_datagram_mode_drops_tails_and_stream_leftovers() -> None:
    f = Framer()
    assert f.feed(FRAMES[0][:5]) == []  # stream: kept
    got = f.feed(FRAMES[1] + FRAMES[2][:4], datagram=True)
    assert [g.raw for g in got] == [FRAMES[1]]
    assert f.discarded_bytes == 5 + 4 and f.pending_bytes == 0
    assert [g.raw for g in f.feed(FRAMES[2], datagram=True)] == [FRAMES[2]]


def test_unknown_ids_pass_without_crc_as_in_pymavlink() -> None:
    frame = bytearray(FRAMES[0])
    frame[7:10] = (77777).to_bytes(3, "little")  # an id no dialect defines
    got = Framer().feed(bytes(frame))
    assert len(got) == 1 and got[0].msgid == 77777
    assert _pymavlink(bytes(frame), []) == [bytes(frame)]
