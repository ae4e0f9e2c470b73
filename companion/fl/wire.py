"""Compact, authenticated datagrams between companions (pure; no sockets, time passed in).

Datagram layout (big-endian), at most ``MAX_DATAGRAM`` = 1,200 bytes::

    magic      2  b"FS"
    version    1  WIRE_VERSION (3; 2 dropped the forecast from UPDATE, 3 added the epoch)
    msg_type   1  MsgType
    swarm_id   4  the swarm this datagram belongs to
    sender     2  sender node id (1..65535)
    round      4  federated round number
    chunk_idx  2  0..chunk_cnt-1
    chunk_cnt  2  1..MAX_CHUNKS
    epoch      8  the sender's epoch, boot << 16 | generation (:mod:`companion.fl.replay`)
    counter    8  per-sender strictly increasing counter (anti-replay)
    length     2  payload bytes in this datagram
    payload    length
    mac        32 HMAC-SHA256(swarm key, every byte before it)

API
---
``codec = WireCodec(swarm_id, node_id, key, counter_start=..., replay=state, on_replay_state=save)``

* ``codec.encode(msg_type, round_no, payload) -> list[bytes]``: one datagram per chunk.
* ``codec.decode(datagram, now_s) -> WireMessage | None``: verify, de-duplicate and reassemble;
  returns the whole message once its last chunk is in, else None. Nothing raises: every
  rejection is counted in ``codec.stats`` (:class:`WireStats`).
* ``encode_weights(list[np.ndarray]) -> bytes`` / ``decode_weights(bytes)``: float32 arrays,
  shape header + raw little-endian data (raises :class:`WireFormatError` on bad input).

Replay: within a sender's epoch its counter must increase; an IPsec-style 64-entry window
accepts reordered datagrams once. Across restarts the epochs protect (threat model and design
in :mod:`companion.fl.replay`): a datagram of an epoch older than the newest accepted from its
sender, or of that epoch after this node restarted, is counted in ``stats.stale_epoch``. Give
the codec the loaded :class:`~companion.fl.replay.ReplayState` (``replay``) and a durable
``on_replay_state`` callback, called *before* a new epoch is used or accepted. Without them
(tests, old callers) the epoch is fixed and ``counter_start`` must exceed anything a previous
run of the same node sent (e.g. ``time.time_ns() // 1000``). Datagrams of another
``WIRE_VERSION`` (version 2 had no epoch) are counted in ``stats.bad_version``.
Chunks of one message (same sender, type, round and chunk count) from different transmissions
are merged, so re-sending an unchanged message, or only the chunks a NACK names
(``encode(.., only=...)``; ``partials()`` lists what is missing), fills the holes left by lost
datagrams. Copies arriving after a message was delivered are counted as duplicates.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import struct
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.fl.replay import ReplayState, boot_of, epoch_of

__all__ = [
    "HEADER",
    "MAC_LEN",
    "MAX_CHUNKS",
    "MAX_DATAGRAM",
    "MAX_PAYLOAD",
    "WIRE_VERSION",
    "MsgType",
    "Partial",
    "WireCodec",
    "WireFormatError",
    "WireMessage",
    "WireStats",
    "decode_weights",
    "encode_weights",
]

MAGIC = b"FS"
WIRE_VERSION = 3
HEADER = struct.Struct(">2sBBIHIHHQQH")
MAC_LEN = 32
MAX_DATAGRAM = 1200
MAX_PAYLOAD = MAX_DATAGRAM - HEADER.size - MAC_LEN
MAX_CHUNKS = 4096
"""Largest message: 4,096 × 1,140 B ≈ 4.6 MB (about 1.1 M float32 weights)."""
REPLAY_WINDOW = 64
MAX_REASSEMBLIES = 64
REASSEMBLY_TIMEOUT_S = 30.0


class WireFormatError(ValueError):
    """A payload could not be encoded or decoded."""


class MsgType(enum.IntEnum):
    """What a datagram carries."""

    HEARTBEAT = 1
    MODEL = 2  # leader -> follower: global model, please train
    UPDATE = 3  # follower -> leader: trained weights and their sample count
    APP = 4  # application payload (e.g. the plan)
    RESULT = 5  # leader -> all: the aggregated global model
    POLL = 6  # leader -> follower: you have the model, your update did not arrive
    NACK = 7  # receiver -> sender: these chunks of your message are missing


@dataclass(frozen=True, slots=True)
class WireMessage:
    """A verified, reassembled message."""

    sender: int
    msg_type: MsgType
    round_no: int
    payload: bytes
    at_s: float


@dataclass(slots=True)
class WireStats:
    """Counters for every datagram seen (accepted or why it was rejected)."""

    datagrams_in: int = 0
    accepted: int = 0
    messages: int = 0
    truncated: int = 0
    oversized: int = 0
    bad_magic: int = 0
    bad_version: int = 0
    wrong_swarm: int = 0
    forged: int = 0
    replayed: int = 0
    stale_epoch: int = 0
    persist_failed: int = 0
    epoch_bumps: int = 0
    malformed: int = 0
    own: int = 0
    duplicate_chunks: int = 0
    reassembly_dropped: int = 0
    datagrams_out: int = 0
    bytes_out: int = 0

    @property
    def rejected(self) -> int:
        """All datagrams refused before reassembly."""
        return (
            self.truncated
            + self.oversized
            + self.bad_magic
            + self.bad_version
            + self.wrong_swarm
            + self.forged
            + self.replayed
            + self.stale_epoch
            + self.persist_failed
            + self.malformed
        )


@dataclass(slots=True)
class _ReplayWindow:
    highest: int = -1
    seen: int = 0  # bit i set: counter highest - i seen

    def check_and_set(self, counter: int) -> bool:
        if counter > self.highest:
            shift = counter - self.highest
            self.seen = ((self.seen << shift) | 1) & ((1 << REPLAY_WINDOW) - 1)
            if self.highest < 0:
                self.seen = 1
            self.highest = counter
            return True
        offset = self.highest - counter
        if offset >= REPLAY_WINDOW or (self.seen >> offset) & 1:
            return False
        self.seen |= 1 << offset
        return True


@dataclass(slots=True)
class _Reassembly:
    count: int
    started_s: float
    last_s: float
    chunks: dict[int, bytes] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Partial:
    """A message being reassembled: which chunks are still missing (for a NACK)."""

    sender: int
    msg_type: MsgType
    round_no: int
    count: int
    missing: tuple[int, ...]
    started_s: float
    last_s: float


class WireCodec:
    """Encodes, authenticates and reassembles one node's datagrams.

    Parameters
    ----------
    swarm_id : int
        32-bit swarm id; datagrams of other swarms are rejected.
    node_id : int
        This node's id (1..65535).
    key : bytes
        The per-swarm HMAC key (at least 16 bytes).
    counter_start : int
        First counter value this node sends (see the module notes).
    max_datagram : int
        Datagram size limit (≤ 1,200).
    replay : ReplayState, optional
        This boot's epoch and the peers' epochs loaded from the last run
        (:func:`companion.fl.replay.begin_boot`); default: epoch ``1 << 16``, no peers.
    on_replay_state : callable, optional
        Persists a new :class:`ReplayState` durably; called before it is used. If it raises
        ``OSError`` the datagram that needed it is dropped (``stats.persist_failed``).
    """

    def __init__(
        self,
        swarm_id: int,
        node_id: int,
        key: bytes,
        *,
        counter_start: int = 1,
        max_datagram: int = MAX_DATAGRAM,
        replay: ReplayState | None = None,
        on_replay_state: Callable[[ReplayState], None] | None = None,
    ) -> None:
        if not 0 <= swarm_id <= 0xFFFFFFFF:
            raise ValueError("swarm_id must fit in 32 bits")
        if not 1 <= node_id <= 0xFFFF:
            raise ValueError("node_id must be 1..65535")
        if len(key) < 16:
            raise ValueError("the swarm key must be at least 16 bytes")
        if not HEADER.size + MAC_LEN < max_datagram <= MAX_DATAGRAM:
            raise ValueError(f"max_datagram must be in ({HEADER.size + MAC_LEN}, {MAX_DATAGRAM}]")
        self.swarm_id = swarm_id
        self.node_id = node_id
        self._key = bytes(key)
        self._counter = max(0, counter_start)
        self.max_datagram = max_datagram
        self.max_payload = max_datagram - HEADER.size - MAC_LEN
        self.stats = WireStats()
        self._windows: dict[int, _ReplayWindow] = {}
        """Windows of the peers' epochs accepted in this run (none for loaded epochs)."""
        state = replay if replay is not None else ReplayState(epoch_of(1))
        self._epoch = state.epoch
        self._peer_epochs: dict[int, int] = dict(state.peers)
        self._save = on_replay_state
        self._partial: dict[tuple[int, int, int, int], _Reassembly] = {}
        self._done: dict[tuple[int, int, int, int], float] = {}

    @property
    def epoch(self) -> int:
        """This node's current send epoch."""
        return self._epoch

    @property
    def replay_state(self) -> ReplayState:
        """What to persist: this node's epoch and the newest epoch accepted per peer."""
        return ReplayState(self._epoch, self._peer_epochs)

    # ------------------------------------------------------------------ out
    def _mac(self, data: bytes) -> bytes:
        return hmac.new(self._key, data, hashlib.sha256).digest()

    def encode(
        self,
        msg_type: MsgType,
        round_no: int,
        payload: bytes,
        *,
        only: Collection[int] | None = None,
    ) -> list[bytes]:
        """Split ``payload`` into authenticated datagrams (one or more chunks).

        ``only`` restricts the output to those chunk indices (selective re-send after a NACK).

        Raises
        ------
        WireFormatError
            If the payload needs more than ``MAX_CHUNKS`` datagrams or ``round_no`` is invalid.
        """
        if not 0 <= round_no <= 0xFFFFFFFF:
            raise WireFormatError("round number must fit in 32 bits")
        step = self.max_payload
        pieces = [payload[i : i + step] for i in range(0, len(payload), step)] or [b""]
        if len(pieces) > MAX_CHUNKS:
            raise WireFormatError(
                f"message of {len(payload)} bytes needs {len(pieces)} chunks (max {MAX_CHUNKS})"
            )
        out: list[bytes] = []
        for idx, piece in enumerate(pieces):
            if only is not None and idx not in only:
                continue
            self._counter += 1
            head = HEADER.pack(
                MAGIC,
                WIRE_VERSION,
                int(msg_type),
                self.swarm_id,
                self.node_id,
                round_no,
                idx,
                len(pieces),
                self._epoch,
                self._counter,
                len(piece),
            )
            body = head + piece
            dgram = body + self._mac(body)
            self.stats.datagrams_out += 1
            self.stats.bytes_out += len(dgram)
            out.append(dgram)
        return out

    # ------------------------------------------------------------------ in
    def decode(self, datagram: bytes, now_s: float) -> WireMessage | None:
        """Verify one datagram; return the complete message when its last chunk arrives."""
        st = self.stats
        st.datagrams_in += 1
        n = len(datagram)
        if n > self.max_datagram:
            st.oversized += 1
            return None
        if n < HEADER.size + MAC_LEN:
            st.truncated += 1
            return None
        magic, version, mtype, swarm, sender, round_no, idx, cnt, epoch, counter, length = (
            HEADER.unpack_from(datagram, 0)
        )
        if magic != MAGIC:
            st.bad_magic += 1
            return None
        if version != WIRE_VERSION:
            st.bad_version += 1
            return None
        if HEADER.size + length + MAC_LEN != n:
            if HEADER.size + length + MAC_LEN > n:
                st.truncated += 1
            else:
                st.malformed += 1
            return None
        body = datagram[: n - MAC_LEN]
        if not hmac.compare_digest(self._mac(body), datagram[n - MAC_LEN :]):
            st.forged += 1
            return None
        # authenticated from here on; reject foreign swarms (same key, different id) too
        if swarm != self.swarm_id:
            st.wrong_swarm += 1
            return None
        if sender == self.node_id:
            st.own += 1
            return None
        try:
            kind = MsgType(mtype)
        except ValueError:
            st.malformed += 1
            return None
        if cnt == 0 or cnt > MAX_CHUNKS or idx >= cnt:
            st.malformed += 1
            return None
        window = self._window(sender, epoch)
        if window is None:
            return None
        if not window.check_and_set(counter):
            st.replayed += 1
            return None
        st.accepted += 1
        piece = bytes(datagram[HEADER.size : HEADER.size + length])
        if cnt == 1:
            st.messages += 1
            return WireMessage(sender, kind, round_no, piece, now_s)
        return self._reassemble(sender, kind, round_no, idx, cnt, piece, now_s)

    def _window(self, sender: int, epoch: int) -> _ReplayWindow | None:
        """The replay window for ``sender``'s ``epoch``; None (counted) if it must be refused."""
        known = self._peer_epochs.get(sender)
        window = self._windows.get(sender)
        if known is not None and (epoch < known or (epoch == known and window is None)):
            self.stats.stale_epoch += 1  # older epoch, or one from before this node restarted
            return None
        if known is not None and epoch == known and window is not None:
            return window
        # a new epoch of this sender: record it durably before accepting anything of it. A new
        # boot (a restart, or a peer heard for the first time) may have loaded our current
        # epoch as already seen, so it refuses it: move on to the next generation (only with
        # persistence; without it the epoch stays fixed, the legacy behaviour).
        new_boot = known is None or boot_of(epoch) > boot_of(known)
        restarted = self._save is not None and new_boot
        own = self._epoch + 1 if restarted else self._epoch
        if self._save is not None:
            try:
                self._save(ReplayState(own, {**self._peer_epochs, sender: epoch}))
            except OSError:
                self.stats.persist_failed += 1
                return None
        if restarted:
            # it refuses our current epoch now (it may have seen it before): move on
            self._epoch = own
            self.stats.epoch_bumps += 1
        self._peer_epochs[sender] = epoch
        window = self._windows[sender] = _ReplayWindow()
        return window

    def _reassemble(
        self,
        sender: int,
        kind: MsgType,
        round_no: int,
        idx: int,
        cnt: int,
        piece: bytes,
        now_s: float,
    ) -> WireMessage | None:
        self._expire(now_s)
        key = (sender, int(kind), round_no, cnt)
        if key in self._done:
            self.stats.duplicate_chunks += 1  # late copy of a message already delivered
            return None
        ra = self._partial.get(key)
        if ra is None:
            if len(self._partial) >= MAX_REASSEMBLIES:
                oldest = min(self._partial, key=lambda k: self._partial[k].started_s)
                del self._partial[oldest]
                self.stats.reassembly_dropped += 1
            ra = self._partial[key] = _Reassembly(cnt, now_s, now_s)
        if idx in ra.chunks:
            self.stats.duplicate_chunks += 1
            return None
        ra.chunks[idx] = piece
        ra.last_s = now_s
        if len(ra.chunks) < cnt:
            return None
        del self._partial[key]
        self._done[key] = now_s
        self.stats.messages += 1
        payload = b"".join(ra.chunks[i] for i in range(cnt))
        return WireMessage(sender, kind, round_no, payload, now_s)

    def _expire(self, now_s: float) -> None:
        stale = [k for k, r in self._partial.items() if now_s - r.started_s > REASSEMBLY_TIMEOUT_S]
        for k in stale:
            del self._partial[k]
            self.stats.reassembly_dropped += 1
        if len(self._done) > 4 * MAX_REASSEMBLIES or any(
            now_s - t > REASSEMBLY_TIMEOUT_S for t in self._done.values()
        ):
            keep = sorted(self._done.items(), key=lambda kv: kv[1])[-MAX_REASSEMBLIES:]
            self._done = {k: t for k, t in keep if now_s - t <= REASSEMBLY_TIMEOUT_S}

    def partials(self) -> list[Partial]:
        """Messages with chunks still missing (oldest first)."""
        out = []
        for (sender, kind, round_no, cnt), ra in self._partial.items():
            missing = tuple(i for i in range(cnt) if i not in ra.chunks)
            out.append(
                Partial(sender, MsgType(kind), round_no, cnt, missing, ra.started_s, ra.last_s)
            )
        return sorted(out, key=lambda p: p.started_s)

    def forget_round(self, sender: int, kind: MsgType, round_no: int) -> None:
        """Drop partial reassemblies of one message (e.g. once it is no longer wanted)."""
        for k in [k for k in self._partial if k[:3] == (sender, int(kind), round_no)]:
            del self._partial[k]


# ---------------------------------------------------------------------- model weights
_WHEAD = struct.Struct("<4sH")
_WMAGIC = b"FSW1"
MAX_WEIGHTS = 16_000_000


def encode_weights(weights: Sequence[npt.ArrayLike]) -> bytes:
    """Serialise arrays as float32: ``FSW1``, count, then per array ndim, dims, raw data."""
    parts = [_WHEAD.pack(_WMAGIC, len(weights))]
    for w in weights:
        a = np.ascontiguousarray(np.asarray(w, dtype="<f4"))
        if a.ndim > 8:
            raise WireFormatError("arrays with more than 8 dimensions are not supported")
        parts.append(struct.pack(f"<B{a.ndim}I", a.ndim, *a.shape))
        parts.append(a.tobytes())
    return b"".join(parts)


def decode_weights(data: bytes) -> list[npt.NDArray[np.float32]]:
    """Inverse of :func:`encode_weights` (raises :class:`WireFormatError` on bad data)."""
    if len(data) < _WHEAD.size:
        raise WireFormatError("weights blob too short")
    magic, count = _WHEAD.unpack_from(data, 0)
    if magic != _WMAGIC:
        raise WireFormatError("weights blob has a bad magic")
    off = _WHEAD.size
    out: list[npt.NDArray[np.float32]] = []
    total = 0
    for _ in range(count):
        if off + 1 > len(data):
            raise WireFormatError("weights blob truncated in an array header")
        ndim = data[off]
        off += 1
        if ndim > 8 or off + 4 * ndim > len(data):
            raise WireFormatError("weights blob has a bad array header")
        shape = struct.unpack_from(f"<{ndim}I", data, off)
        off += 4 * ndim
        size = 1
        for d in shape:
            size *= d
        total += size
        if total > MAX_WEIGHTS or off + 4 * size > len(data):
            raise WireFormatError("weights blob truncated or too large")
        arr = np.frombuffer(data, dtype="<f4", count=size, offset=off).reshape(shape)
        out.append(arr.astype(np.float32, copy=True))
        off += 4 * size
    if off != len(data):
        raise WireFormatError("weights blob has trailing bytes")
    return out
