"""Reliable transfer: a lost chunk is NACKed after the delay and re-sent alone; bounded NACKs."""

from __future__ import annotations

from companion.fl.transfer import OUTBOX_SIZE, ReliableTransfer
from companion.fl.wire import MsgType, WireCodec

KEY = b"swarm-key-0123456789abcdef-ABCDEF"


def _pair() -> tuple[ReliableTransfer, ReliableTransfer]:
    a = ReliableTransfer(WireCodec(7, 1, KEY), (2,), nack_delay_s=0.1, max_nacks=2)
    b = ReliableTransfer(WireCodec(7, 2, KEY), (1,), nack_delay_s=0.1, max_nacks=2)
    return a, b


def test_a_lost_chunk_is_nacked_and_re_sent_alone() -> None:
    a, b = _pair()
    payload = bytes(range(256)) * 20  # several datagrams
    a.send(2, MsgType.MODEL, 3, payload)
    sent = a.take()
    assert len(sent) > 2 and all(dest == 2 for dest, _ in sent)
    got = [b.wire.decode(d, 0.0) for i, (_, d) in enumerate(sent) if i != 1]  # chunk 1 lost
    assert all(m is None for m in got)
    assert b.next_nack_s() == 0.1
    b.send_nacks(0.05)
    assert b.take() == []  # not due yet
    b.send_nacks(0.1)
    ((dest, nack),) = b.take()
    assert dest == 1 and b.nacks_sent == 1
    msg = a.wire.decode(nack, 0.11)
    assert msg is not None and msg.msg_type is MsgType.NACK
    a.on_nack(msg)
    ((_, again),) = a.take()
    assert a.chunks_resent == 1
    done = b.wire.decode(again, 0.12)
    assert done is not None and done.payload == payload and done.round_no == 3


def test_nacks_per_message_are_bounded_and_unknown_messages_ignored() -> None:
    a, b = _pair()
    a.send(2, MsgType.MODEL, 1, b"x" * 3000)
    first, *_ = a.take()
    b.wire.decode(first[1], 0.0)
    for k in range(5):
        b.send_nacks(1.0 + k)
    assert b.nacks_sent == 2  # max_nacks
    nack = b.take()[0][1]
    fresh = ReliableTransfer(WireCodec(7, 1, KEY), (2,), nack_delay_s=0.1, max_nacks=2)
    msg = fresh.wire.decode(nack, 0.0)
    assert msg is not None
    fresh.on_nack(msg)  # nothing in its outbox: nothing re-sent, nothing counted
    assert fresh.take() == [] and fresh.bad_nacks == 0


def test_outbox_keeps_the_newest_chunked_messages_only() -> None:
    a, _ = _pair()
    for r in range(OUTBOX_SIZE + 3):
        a.send(2, MsgType.MODEL, r, b"y" * 3000)
    assert len(a._outbox) == OUTBOX_SIZE
    assert (int(MsgType.MODEL), 0) not in a._outbox
