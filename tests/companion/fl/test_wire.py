"""The federated datagram format: chunking, HMAC, replay window, rejections counted."""

from __future__ import annotations

import random
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.fl.wire import (
    HEADER,
    MAC_LEN,
    MAX_DATAGRAM,
    MsgType,
    WireCodec,
    WireFormatError,
    decode_weights,
    encode_weights,
)

KEY = bytes(range(32))


def _pair() -> tuple[WireCodec, WireCodec]:
    return WireCodec(7, 1, KEY, counter_start=1000), WireCodec(7, 2, KEY)


def test_single_datagram_round_trip() -> None:
    a, b = _pair()
    (d,) = a.encode(MsgType.HEARTBEAT, 5, b"hello")
    assert len(d) == HEADER.size + 5 + MAC_LEN
    m = b.decode(d, 1.0)
    assert m is not None and m.sender == 1 and m.round_no == 5 and m.payload == b"hello"
    assert m.msg_type is MsgType.HEARTBEAT and b.stats.accepted == 1


def test_large_model_is_chunked_and_reassembled_in_any_order() -> None:
    a, b = _pair()
    rng = np.random.default_rng(0)
    weights = [rng.normal(size=(64, 32)).astype(np.float32), rng.normal(size=32).astype(np.float32)]
    blob = encode_weights(weights)
    dgrams = a.encode(MsgType.MODEL, 3, blob)
    assert len(dgrams) > 5 and all(len(d) <= MAX_DATAGRAM for d in dgrams)
    random.Random(1).shuffle(dgrams)
    got = [m for m in (b.decode(d, 0.0) for d in dgrams) if m is not None]
    assert len(got) == 1
    back = decode_weights(got[0].payload)
    assert all(np.array_equal(x, y) for x, y in zip(back, weights, strict=True))


def test_resend_fills_holes_from_lost_chunks() -> None:
    a, b = _pair()
    blob = bytes(range(256)) * 20
    first = a.encode(MsgType.UPDATE, 1, blob)
    second = a.encode(MsgType.UPDATE, 1, blob)  # the same message sent again
    assert all(b.decode(d, 0.0) is None for d in first[::2])  # only even chunks arrive
    msgs = [m for m in (b.decode(d, 0.1) for d in second) if m is not None]
    assert len(msgs) == 1 and msgs[0].payload == blob
    # 0 and 2 again, and 4 after the message was delivered: all counted, none re-delivered
    assert b.stats.duplicate_chunks == 3
    assert b.partials() == []


def test_selective_resend_of_missing_chunks() -> None:
    a, b = _pair()
    blob = bytes(range(256)) * 20
    first = a.encode(MsgType.MODEL, 4, blob)
    for i, d in enumerate(first):
        if i not in (1, 3):
            assert b.decode(d, 0.0) is None
    (p,) = b.partials()
    assert (p.sender, p.msg_type, p.round_no, p.missing) == (1, MsgType.MODEL, 4, (1, 3))
    again = a.encode(MsgType.MODEL, 4, blob, only={1, 3})
    assert len(again) == 2
    msgs = [m for m in (b.decode(d, 0.1) for d in again) if m is not None]
    assert len(msgs) == 1 and msgs[0].payload == blob


def test_forged_replayed_truncated_oversized_are_rejected_and_counted() -> None:
    a, b = _pair()
    (good,) = a.encode(MsgType.APP, 1, b"plan")
    forged = bytearray(good)
    forged[HEADER.size] ^= 0x01  # flip a payload bit
    assert b.decode(bytes(forged), 0.0) is None
    assert b.stats.forged == 1
    other_key = WireCodec(7, 1, bytes(32), counter_start=5000)
    assert b.decode(other_key.encode(MsgType.APP, 1, b"x")[0], 0.0) is None
    assert b.stats.forged == 2
    assert b.decode(good, 0.0) is not None
    assert b.decode(good, 0.0) is None  # replay
    assert b.stats.replayed == 1
    (nxt,) = a.encode(MsgType.APP, 1, b"plan2")
    assert b.decode(nxt[:-5], 0.0) is None
    assert b.decode(nxt[:10], 0.0) is None
    assert b.stats.truncated == 2
    assert b.decode(nxt + bytes(MAX_DATAGRAM), 0.0) is None
    assert b.stats.oversized == 1
    assert b.decode(b"XX" + nxt[2:], 0.0) is None
    assert b.stats.bad_magic == 1
    assert b.decode(nxt, 0.0) is not None  # still fine after all that
    assert b.stats.rejected == 7


def test_reordered_datagrams_inside_window_are_accepted_once() -> None:
    a, b = _pair()
    dgrams = [a.encode(MsgType.HEARTBEAT, 0, bytes([i]))[0] for i in range(10)]
    order = [9, 3, 5, 0, 1, 2, 4, 6, 7, 8]
    got = [b.decode(dgrams[i], 0.0) for i in order]
    assert all(m is not None for m in got)
    assert all(b.decode(dgrams[i], 0.0) is None for i in range(10))
    assert b.stats.replayed == 10


def test_counter_too_old_outside_window_is_replay() -> None:
    a, b = _pair()
    old = a.encode(MsgType.HEARTBEAT, 0, b"")[0]
    for _ in range(100):
        assert b.decode(a.encode(MsgType.HEARTBEAT, 0, b"")[0], 0.0) is not None
    assert b.decode(old, 0.0) is None and b.stats.replayed == 1


def test_wrong_swarm_and_own_datagrams() -> None:
    _, b = _pair()
    foreign = WireCodec(8, 3, KEY)
    assert b.decode(foreign.encode(MsgType.APP, 0, b"x")[0], 0.0) is None
    assert b.stats.wrong_swarm == 1
    me = WireCodec(7, 2, KEY, counter_start=10)
    assert b.decode(me.encode(MsgType.APP, 0, b"x")[0], 0.0) is None
    assert b.stats.own == 1


def test_bad_version_counted() -> None:
    a, b = _pair()
    (d,) = a.encode(MsgType.APP, 0, b"x")
    raw = bytearray(d)
    raw[2] = 9
    assert b.decode(bytes(raw), 0.0) is None and b.stats.bad_version == 1


def test_weights_codec_rejects_bad_blobs() -> None:
    w = [np.ones((3, 4), np.float32), np.arange(5, dtype=np.float32)]
    blob = encode_weights(w)
    assert [x.shape for x in decode_weights(blob)] == [(3, 4), (5,)]
    for bad in [b"", b"XXXX\x00\x01", blob[:-1], blob + b"\x00"]:
        with pytest.raises(WireFormatError):
            decode_weights(bad)
    huge = struct.pack("<4sH", b"FSW1", 1) + struct.pack("<BII", 2, 100000, 100000)
    with pytest.raises(WireFormatError):
        decode_weights(huge)


def test_message_too_large_to_chunk_raises() -> None:
    a, _ = _pair()
    with pytest.raises(WireFormatError):
        a.encode(MsgType.MODEL, 0, bytes(4097 * 1140))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=1400))
def test_random_datagrams_never_raise(data: bytes) -> None:
    _, b = _pair()
    assert b.decode(data, 0.0) is None
    assert b.stats.rejected == 1
