"""Reliable transfer of chunked messages: an outbox and selective re-sends by NACK (pure).

A message longer than one datagram is chunked by :class:`~companion.fl.wire.WireCodec`. The
sender keeps the last ``OUTBOX_SIZE`` chunked messages. A receiver holding a partly reassembled
message that has not progressed for ``nack_delay_s`` sends its sender a NACK with a bitmap of the
missing chunks (at most ``max_nacks`` per message); the sender re-sends just those chunks. Chunks
of a message already delivered are dropped by the codec, never re-delivered.

NACK payload: the message type (u8) and chunk count (u16) of the message, then a bitmap of the
missing chunks (bit ``i % 8`` of byte ``i // 8`` set = chunk ``i`` missing).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from companion.fl.wire import MsgType, Partial, WireCodec, WireMessage

OUTBOX_SIZE = 16
"""Chunked messages kept for selective re-sends."""

_NACK = struct.Struct(">BH")


class ReliableTransfer:
    """Outgoing datagrams of one node, with selective repeat of lost chunks.

    Parameters
    ----------
    wire : WireCodec
        This node's codec (it also holds the partial messages being reassembled).
    others : sequence of int
        The peers whose partial messages are NACKed.
    nack_delay_s, max_nacks : float, int
        See the module docstring.
    """

    def __init__(
        self, wire: WireCodec, others: Sequence[int], *, nack_delay_s: float, max_nacks: int
    ) -> None:
        self.wire = wire
        self.others = tuple(others)
        self.nack_delay_s = nack_delay_s
        self.max_nacks = max_nacks
        self.nacks_sent = 0
        self.chunks_resent = 0
        self.bad_nacks = 0
        self._out: list[tuple[int, bytes]] = []
        self._outbox: dict[tuple[int, int], bytes] = {}
        self._nacked: dict[tuple[int, int, int], tuple[int, float]] = {}

    def send(self, dest: int, kind: MsgType, round_no: int, payload: bytes) -> None:
        """Queue one message to ``dest`` (chunked ones are kept for re-sends)."""
        if len(payload) > self.wire.max_payload:
            key = (int(kind), round_no)
            self._outbox.pop(key, None)
            self._outbox[key] = payload
            while len(self._outbox) > OUTBOX_SIZE:
                del self._outbox[next(iter(self._outbox))]
        for d in self.wire.encode(kind, round_no, payload):
            self._out.append((dest, d))

    def send_many(self, dests: Sequence[int], kind: MsgType, round_no: int, payload: bytes) -> None:
        """Queue the same message to each of ``dests``."""
        for dest in dests:
            self.send(dest, kind, round_no, payload)

    def take(self) -> list[tuple[int, bytes]]:
        """The queued ``(peer id, datagram)`` pairs (the queue is emptied)."""
        out, self._out = self._out, []
        return out

    def _nack_due(self) -> list[tuple[float, Partial]]:
        out = []
        for p in self.wire.partials():
            if p.sender not in self.others:
                continue
            count, last = self._nacked.get((p.sender, int(p.msg_type), p.round_no), (0, -math.inf))
            if count >= self.max_nacks:
                continue
            out.append((max(p.last_s, last) + self.nack_delay_s, p))
        return out

    def next_nack_s(self) -> float | None:
        """When the next NACK is due (``None``: no partial message waits)."""
        due = self._nack_due()
        return min(t for t, _ in due) if due else None

    def send_nacks(self, now_s: float) -> None:
        """NACK every stalled partial message whose delay has passed."""
        for t, p in self._nack_due():
            if t > now_s:
                continue
            key = (p.sender, int(p.msg_type), p.round_no)
            count, _ = self._nacked.get(key, (0, -math.inf))
            self._nacked[key] = (count + 1, now_s)
            bitmap = bytearray((p.count + 7) // 8)
            for i in p.missing:
                bitmap[i // 8] |= 1 << (i % 8)
            self.nacks_sent += 1
            payload = _NACK.pack(int(p.msg_type), p.count) + bytes(bitmap)
            self.send(p.sender, MsgType.NACK, p.round_no, payload)
        if len(self._nacked) > 4 * OUTBOX_SIZE:
            live = {(p.sender, int(p.msg_type), p.round_no) for p in self.wire.partials()}
            self._nacked = {k: v for k, v in self._nacked.items() if k in live}

    def on_nack(self, msg: WireMessage) -> None:
        """Re-send the chunks a NACK names (a NACK that does not fit the message is counted)."""
        kind, count = _NACK.unpack_from(msg.payload, 0)
        payload = self._outbox.get((kind, msg.round_no))
        if payload is None:
            return
        step = self.wire.max_payload
        if (len(payload) + step - 1) // step != count:
            self.bad_nacks += 1
            return
        bitmap = msg.payload[_NACK.size :]
        missing = {
            i for i in range(count) if i // 8 < len(bitmap) and (bitmap[i // 8] >> (i % 8)) & 1
        }
        self.chunks_resent += len(missing)
        for d in self.wire.encode(MsgType(kind), msg.round_no, payload, only=missing):
            self._out.append((msg.sender, d))
