"""Sans-IO federated round state machine with leader election (pure; time passed in as ``now_s``).

API
---
``node = RoundNode(RoundConfig(node_id=2, peers=(1, 2, 3), swarm_id=7, key=b"...32 bytes..."),
initial_weights=[...])``

* ``node.receive(datagram, now_s) -> list[RoundEvent]``: a datagram from a peer (any address;
  the authenticated sender id inside counts).
* ``node.handle_timer(now_s) -> list[RoundEvent]`` when ``node.get_timer()`` is reached.
* ``node.datagrams_to_send(now_s) -> list[tuple[int, bytes]]``: ``(peer id, datagram)`` pairs;
  the edge maps ids to UDP addresses.
* Leader only: ``node.start_round(now_s) -> int`` (raises :class:`NotLeaderError` /
  :class:`RoundInProgressError`).
* Everyone (the leader trains too): on :class:`TrainRequested`, train on the global model and
  call ``node.submit_update(weights, n_samples, ttf_s, uptime_s, now_s)``.
* ``node.broadcast_app(payload, now_s, tag=0)``: an authenticated application message (e.g.
  the composed plan) to every peer, delivered there as :class:`AppMessage`.

Protocol
--------
Every node broadcasts HEARTBEAT (the leader it follows, the model round it holds, the round it
works on, the highest round seen) each ``heartbeat_interval_s``. The leader sends MODEL (the
global model) to the live followers; each trains and answers UPDATE (weights, sample count,
predicted time to failure and uptime). Every ``resend_interval_s``, at most ``max_resends``
times per follower and round, the leader re-sends to a follower whose update is missing: MODEL
again if its heartbeat shows it never got the model, a one-datagram POLL if its heartbeat says
it already sent its update (which then got lost; the follower re-sends it unchanged), and
nothing while it is still training. The leader aggregates with FedAvg as
soon as every expected update is in, or at ``round_deadline_s`` if at least a quorum is in (the
others are recorded as stragglers), then broadcasts RESULT; a follower whose heartbeat still
shows an older model gets RESULT again (bounded). Without a quorum the round fails and
everyone keeps the last global model; so does a follower that misses a round.

Lost chunks: a node holding a partly reassembled message that has not progressed for
``nack_delay_s`` sends its sender a NACK with a bitmap of the missing chunks (at most
``max_nacks`` per message); the sender re-sends just those chunks from its outbox of recent
chunked messages. Chunks of a message already delivered are dropped, never re-delivered.

Leader loss: a node that has not heard its leader for ``leader_timeout_s`` picks the lowest id
among the live nodes (heard within ``peer_timeout_s``, itself included), without the old
leader. A new node first listens for ``join_wait_s`` and adopts a leader it hears claim the
role; if two nodes both claim, the lower id wins. With the same view every node therefore
chooses the same leader.

Aggregation uses :func:`companion.fl.aggregate.fedavg` (sample-weighted FedAvg).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.fl.aggregate import ClientUpdate
from companion.fl.aggregate import fedavg as aggregate_fedavg
from companion.fl.wire import (
    MsgType,
    Partial,
    WireCodec,
    WireFormatError,
    WireMessage,
    decode_weights,
    encode_weights,
)

__all__ = [
    "AppMessage",
    "GlobalModelUpdated",
    "LeaderChanged",
    "NoTrainingRequestError",
    "NotLeaderError",
    "Prediction",
    "RoundCompleted",
    "RoundConfig",
    "RoundError",
    "RoundEvent",
    "RoundFailed",
    "RoundInProgressError",
    "RoundNode",
    "RoundResult",
    "RoundStats",
    "TrainRequested",
    "Weights",
    "fedavg",
]

Weights = list[npt.NDArray[np.float32]]

_HB = struct.Struct(">HIIII")  # leader (0 = none), model round, working, submitted, highest seen
_MODEL = struct.Struct(">I")  # model round of the weights that follow
_UPDATE = struct.Struct(">Idd")  # n_samples, ttf_s, uptime_s
_APP = struct.Struct(">H")  # tag
_NACK = struct.Struct(">BH")  # message type, chunk count; then a bitmap of missing chunks
OUTBOX_SIZE = 16


class RoundError(RuntimeError):
    """Base class of the round machine's usage errors."""


class NotLeaderError(RoundError):
    """Only the leader can start a round."""


class RoundInProgressError(RoundError):
    """A round is already running."""


class NoTrainingRequestError(RoundError):
    """``submit_update`` without a pending :class:`TrainRequested`."""


def fedavg(updates: Sequence[tuple[Sequence[npt.ArrayLike], int]]) -> Weights:
    """Federated averaging, the sample-weighted mean of each layer, as float32 arrays.

    A thin adapter over :func:`companion.fl.aggregate.fedavg` (the project's one FedAvg) for
    ``(weights, n_samples)`` pairs.

    Raises
    ------
    ValueError
        No updates, mismatched shapes, non-finite weights or a non-positive sample count
        (:class:`companion.fl.aggregate.AggregationError` is a ``ValueError``).
    """
    clients = [
        ClientUpdate(str(i), [np.asarray(a, dtype=np.float64) for a in w], float(n))
        for i, (w, n) in enumerate(updates)
    ]
    return [a.astype(np.float32) for a in aggregate_fedavg(clients)]


@dataclass(frozen=True, slots=True)
class RoundConfig:
    """Settings of one node of the federated swarm.

    Attributes
    ----------
    node_id : int
        This node (the drone's id, 1..65535).
    peers : tuple[int, ...]
        Every node of the swarm (this one included).
    swarm_id : int
        32-bit swarm id carried in every datagram.
    key : bytes
        Per-swarm HMAC-SHA256 key (≥ 16 bytes).
    counter_start : int
        First anti-replay counter (the edge passes ``time.time_ns() // 1000``).
    round_deadline_s : float
        The leader aggregates at this deadline if a quorum is in.
    quorum_fraction : float
        Fraction of the expected participants needed at the deadline (at least one).
    resend_interval_s, max_resends : float, int
        Re-send period and bound (per follower and round).
    heartbeat_interval_s : float
        Heartbeat period.
    leader_timeout_s : float
        Leader silence after which a new leader is chosen.
    peer_timeout_s : float
        A peer not heard for this long is not live.
    join_wait_s : float
        Listening time before a new node elects a leader itself.
    """

    node_id: int
    peers: tuple[int, ...]
    swarm_id: int
    key: bytes = field(repr=False)
    counter_start: int = 1
    round_deadline_s: float = 10.0
    quorum_fraction: float = 0.5
    resend_interval_s: float = 1.0
    max_resends: int = 3
    heartbeat_interval_s: float = 0.5
    leader_timeout_s: float = 3.0
    peer_timeout_s: float = 3.0
    join_wait_s: float = 2.0
    nack_delay_s: float = 0.1
    max_nacks: int = 10

    def __post_init__(self) -> None:
        if self.node_id not in self.peers:
            raise ValueError(f"node_id {self.node_id} must be one of peers {self.peers}")
        if any(not 1 <= p <= 0xFFFF for p in self.peers):
            raise ValueError("peer ids must be 1..65535")
        if not 0.0 < self.quorum_fraction <= 1.0:
            raise ValueError("quorum_fraction must be in (0, 1]")
        for name in ("round_deadline_s", "resend_interval_s", "heartbeat_interval_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.leader_timeout_s <= self.heartbeat_interval_s:
            raise ValueError("leader_timeout_s must exceed heartbeat_interval_s")


@dataclass(frozen=True, slots=True)
class Prediction:
    """A participant's predictions sent with its update."""

    node_id: int
    ttf_s: float
    uptime_s: float
    n_samples: int


@dataclass(frozen=True, slots=True)
class RoundResult:
    """What the leader aggregated."""

    round_no: int
    weights: Weights
    participants: tuple[int, ...]
    stragglers: tuple[int, ...]
    n_samples: int
    predictions: tuple[Prediction, ...]
    started_s: float
    finished_s: float
    resends: int

    @property
    def duration_s(self) -> float:
        """Round time from start to aggregation."""
        return self.finished_s - self.started_s


@dataclass(frozen=True, slots=True)
class TrainRequested:
    """Train on ``weights`` (the global model) and call ``submit_update``."""

    round_no: int
    weights: Weights
    leader_id: int
    at_s: float


@dataclass(frozen=True, slots=True)
class GlobalModelUpdated:
    """A new global model (aggregate of ``round_no``) arrived or was made here."""

    round_no: int
    weights: Weights
    at_s: float


@dataclass(frozen=True, slots=True)
class RoundCompleted:
    """Leader: the round was aggregated."""

    result: RoundResult


@dataclass(frozen=True, slots=True)
class RoundFailed:
    """Leader: no quorum by the deadline, or the leader stepped down; the model is kept."""

    round_no: int
    reason: str
    arrived: tuple[int, ...]
    stragglers: tuple[int, ...]
    at_s: float


@dataclass(frozen=True, slots=True)
class LeaderChanged:
    """This node now follows ``new_leader`` (``is_self`` when it leads)."""

    old_leader: int | None
    new_leader: int
    is_self: bool
    reason: str
    at_s: float


@dataclass(frozen=True, slots=True)
class AppMessage:
    """An application payload broadcast by a peer (e.g. the plan)."""

    sender: int
    tag: int
    payload: bytes
    at_s: float


RoundEvent = (
    TrainRequested | GlobalModelUpdated | RoundCompleted | RoundFailed | LeaderChanged | AppMessage
)


@dataclass(slots=True)
class RoundStats:
    """Round-level counters (datagram-level ones are in ``node.wire.stats``)."""

    rounds_started: int = 0
    rounds_completed: int = 0
    rounds_failed: int = 0
    model_resends: int = 0
    polls: int = 0
    result_resends: int = 0
    update_resends: int = 0
    late_updates: int = 0
    bad_payloads: int = 0
    ignored: int = 0
    leader_changes: int = 0
    nacks_sent: int = 0
    chunks_resent: int = 0


@dataclass(slots=True)
class _Update:
    weights: Weights
    n_samples: int
    ttf_s: float
    uptime_s: float


@dataclass(slots=True)
class _ActiveRound:
    round_no: int
    started_s: float
    deadline_s: float
    expected: set[int]
    model_payload: bytes
    updates: dict[int, _Update] = field(default_factory=dict)
    resends: dict[int, int] = field(default_factory=dict)
    next_resend_s: float = 0.0
    total_resends: int = 0


class RoundNode:
    """One companion's side of the federated rounds (leader or follower).

    Parameters
    ----------
    config : RoundConfig
        Node settings.
    initial_weights : sequence of arrays
        The model this node starts with (round 0).
    """

    def __init__(self, config: RoundConfig, initial_weights: Sequence[npt.ArrayLike]) -> None:
        self.config = config
        self.wire = WireCodec(
            config.swarm_id, config.node_id, config.key, counter_start=config.counter_start
        )
        self.stats = RoundStats()
        self.global_weights: Weights = [np.asarray(w, dtype=np.float32) for w in initial_weights]
        self.model_round = 0
        self.leader: int | None = None
        self._others = tuple(sorted(p for p in set(config.peers) if p != config.node_id))
        self._t0: float | None = None
        self._last_heard: dict[int, float] = {}
        self._peer_model_round: dict[int, int] = {}
        self._peer_working_round: dict[int, int] = {}
        self._peer_submitted_round: dict[int, int] = {}
        self._app_seq = 0
        self._outbox: dict[tuple[int, int], bytes] = {}
        self._nacked: dict[tuple[int, int, int], tuple[int, float]] = {}
        self._round_seen = 0
        self._next_hb_s = 0.0
        self._out: list[tuple[int, bytes]] = []
        self._events: list[RoundEvent] = []
        self._active: _ActiveRound | None = None
        self._result_payload: bytes | None = None
        self._result_resends: dict[int, tuple[int, int, float]] = {}
        self._train_round = 0  # newest round we were asked to train for
        self._train_pending = False
        self._submitted: dict[int, bytes] = {}

    # ------------------------------------------------------------------ properties
    @property
    def node_id(self) -> int:
        """This node's id."""
        return self.config.node_id

    @property
    def is_leader(self) -> bool:
        """True when this node leads."""
        return self.leader == self.config.node_id

    @property
    def round_active(self) -> bool:
        """Leader: a round is collecting updates."""
        return self._active is not None

    def live_nodes(self, now_s: float) -> set[int]:
        """Nodes heard within ``peer_timeout_s``, plus this one."""
        t = self.config.peer_timeout_s
        live = {p for p, at in self._last_heard.items() if now_s - at <= t}
        live.add(self.config.node_id)
        return live

    # ------------------------------------------------------------------ plumbing
    def _start_clock(self, now_s: float) -> None:
        if self._t0 is None:
            self._t0 = now_s
            self._next_hb_s = now_s

    def _take(self) -> list[RoundEvent]:
        ev, self._events = self._events, []
        return ev

    def _send(self, dest: int, kind: MsgType, round_no: int, payload: bytes) -> None:
        if len(payload) > self.wire.max_payload:  # chunked: keep it for selective re-sends
            key = (int(kind), round_no)
            self._outbox.pop(key, None)
            self._outbox[key] = payload
            while len(self._outbox) > OUTBOX_SIZE:
                del self._outbox[next(iter(self._outbox))]
        for d in self.wire.encode(kind, round_no, payload):
            self._out.append((dest, d))

    def _send_many(
        self, dests: Sequence[int], kind: MsgType, round_no: int, payload: bytes
    ) -> None:
        for dest in dests:
            self._send(dest, kind, round_no, payload)

    def datagrams_to_send(self, now_s: float) -> list[tuple[int, bytes]]:
        """``(peer id, datagram)`` pairs to transmit now (runs due timers first)."""
        self._advance(now_s)
        out, self._out = self._out, []
        return out

    def handle_timer(self, now_s: float) -> list[RoundEvent]:
        """Heartbeats, re-sends, deadlines and leader checks that are due."""
        self._advance(now_s)
        return self._take()

    def get_timer(self) -> float | None:
        """Absolute time of the next timer."""
        times = [self._next_hb_s]
        if self._t0 is not None and self.leader is None:
            times.append(self._t0 + self.config.join_wait_s)
        if self.leader is not None and not self.is_leader:
            heard = self._last_heard.get(self.leader, self._t0 or 0.0)
            times.append(heard + self.config.leader_timeout_s)
        if self._active is not None:
            times.append(min(self._active.deadline_s, self._active.next_resend_s))
        nack = self._next_nack_s()
        if nack is not None:
            times.append(nack)
        return min(times)

    # ------------------------------------------------------------------ selective repeat
    def _nack_due(self) -> list[tuple[float, Partial]]:
        out = []
        for p in self.wire.partials():
            if p.sender not in self._others:
                continue
            count, last = self._nacked.get((p.sender, int(p.msg_type), p.round_no), (0, -math.inf))
            if count >= self.config.max_nacks:
                continue
            out.append((max(p.last_s, last) + self.config.nack_delay_s, p))
        return out

    def _next_nack_s(self) -> float | None:
        due = self._nack_due()
        return min(t for t, _ in due) if due else None

    def _send_nacks(self, now_s: float) -> None:
        for t, p in self._nack_due():
            if t > now_s:
                continue
            key = (p.sender, int(p.msg_type), p.round_no)
            count, _ = self._nacked.get(key, (0, -math.inf))
            self._nacked[key] = (count + 1, now_s)
            bitmap = bytearray((p.count + 7) // 8)
            for i in p.missing:
                bitmap[i // 8] |= 1 << (i % 8)
            self.stats.nacks_sent += 1
            payload = _NACK.pack(int(p.msg_type), p.count) + bytes(bitmap)
            self._send(p.sender, MsgType.NACK, p.round_no, payload)
        if len(self._nacked) > 4 * OUTBOX_SIZE:
            live = {(p.sender, int(p.msg_type), p.round_no) for p in self.wire.partials()}
            self._nacked = {k: v for k, v in self._nacked.items() if k in live}

    def _on_nack(self, msg: WireMessage) -> None:
        kind, count = _NACK.unpack_from(msg.payload, 0)
        payload = self._outbox.get((kind, msg.round_no))
        if payload is None:
            return
        step = self.wire.max_payload
        if (len(payload) + step - 1) // step != count:
            self.stats.bad_payloads += 1
            return
        bitmap = msg.payload[_NACK.size :]
        missing = {
            i for i in range(count) if i // 8 < len(bitmap) and (bitmap[i // 8] >> (i % 8)) & 1
        }
        self.stats.chunks_resent += len(missing)
        for d in self.wire.encode(MsgType(kind), msg.round_no, payload, only=missing):
            self._out.append((msg.sender, d))

    # ------------------------------------------------------------------ timers
    def _advance(self, now_s: float) -> None:
        self._start_clock(now_s)
        self._check_leader(now_s)
        if self._active is not None:
            self._leader_timers(now_s)
        self._send_nacks(now_s)
        if now_s >= self._next_hb_s:
            self._heartbeat(now_s)
            self._next_hb_s += self.config.heartbeat_interval_s
            if self._next_hb_s <= now_s:
                self._next_hb_s = now_s + self.config.heartbeat_interval_s

    def _heartbeat(self, now_s: float) -> None:
        working = self._active.round_no if self._active is not None else self._train_round
        submitted = max(self._submitted, default=0)
        payload = _HB.pack(self.leader or 0, self.model_round, working, submitted, self._round_seen)
        self._send_many(self._others, MsgType.HEARTBEAT, self.model_round, payload)

    def _set_leader(self, new: int, reason: str, now_s: float) -> None:
        old = self.leader
        if old == new:
            return
        if old == self.config.node_id and self._active is not None:
            a = self._active
            self._active = None
            self.stats.rounds_failed += 1
            self._events.append(
                RoundFailed(a.round_no, "stepped down", tuple(sorted(a.updates)), (), now_s)
            )
        self.leader = new
        self.stats.leader_changes += 1
        self._events.append(LeaderChanged(old, new, new == self.config.node_id, reason, now_s))

    def _check_leader(self, now_s: float) -> None:
        cfg = self.config
        assert self._t0 is not None
        if self.leader is None:
            if now_s - self._t0 >= cfg.join_wait_s:
                self._set_leader(min(self.live_nodes(now_s)), "election", now_s)
            return
        if self.is_leader:
            return
        heard = self._last_heard.get(self.leader, self._t0)
        if now_s - heard >= cfg.leader_timeout_s:
            dead = self.leader
            candidates = self.live_nodes(now_s) - {dead}
            self._set_leader(min(candidates), f"leader {dead} silent", now_s)

    def _leader_timers(self, now_s: float) -> None:
        a = self._active
        assert a is not None
        cfg = self.config
        if now_s >= a.deadline_s:
            quorum = max(1, math.ceil(cfg.quorum_fraction * len(a.expected)))
            if len(a.updates) >= quorum:
                self._aggregate(now_s)
            else:
                self._active = None
                self.stats.rounds_failed += 1
                missing = tuple(sorted(a.expected - set(a.updates)))
                self._events.append(
                    RoundFailed(
                        a.round_no,
                        f"only {len(a.updates)} of {len(a.expected)} updates (quorum {quorum})",
                        tuple(sorted(a.updates)),
                        missing,
                        now_s,
                    )
                )
            return
        if now_s >= a.next_resend_s:
            a.next_resend_s = now_s + cfg.resend_interval_s
            for peer in sorted(a.expected - set(a.updates) - {cfg.node_id}):
                if a.resends.get(peer, 0) >= cfg.max_resends:
                    continue
                has_model = self._peer_working_round.get(peer, 0) >= a.round_no
                has_sent = self._peer_submitted_round.get(peer, 0) >= a.round_no
                if has_model and not has_sent:
                    continue  # still training (its heartbeat says so): nothing to re-send
                a.resends[peer] = a.resends.get(peer, 0) + 1
                a.total_resends += 1
                if has_sent:
                    # its update was lost on the way: ask for it again (one small datagram)
                    self.stats.polls += 1
                    self._send(peer, MsgType.POLL, a.round_no, b"")
                else:
                    self.stats.model_resends += 1
                    self._send(peer, MsgType.MODEL, a.round_no, a.model_payload)

    # ------------------------------------------------------------------ leader API
    def start_round(self, now_s: float) -> int:
        """Leader: send the global model to the live followers; returns the round number.

        Raises
        ------
        NotLeaderError
            This node is not the leader.
        RoundInProgressError
            A round is already collecting updates.
        """
        self._advance(now_s)
        if not self.is_leader:
            raise NotLeaderError(f"node {self.node_id} is not the leader (leader: {self.leader})")
        if self._active is not None:
            raise RoundInProgressError(f"round {self._active.round_no} is still running")
        cfg = self.config
        round_no = max(self._round_seen, self.model_round, self._train_round) + 1
        self._round_seen = round_no
        payload = _MODEL.pack(self.model_round) + encode_weights(self.global_weights)
        expected = (self.live_nodes(now_s) & set(cfg.peers)) | {cfg.node_id}
        self._active = _ActiveRound(
            round_no,
            now_s,
            now_s + cfg.round_deadline_s,
            expected,
            payload,
            next_resend_s=now_s + cfg.resend_interval_s,
        )
        self.stats.rounds_started += 1
        self._send_many(sorted(expected - {cfg.node_id}), MsgType.MODEL, round_no, payload)
        self._train_round = round_no
        self._train_pending = True
        self._events.append(
            TrainRequested(round_no, self._copy(self.global_weights), cfg.node_id, now_s)
        )
        return round_no

    def _aggregate(self, now_s: float) -> None:
        a = self._active
        assert a is not None
        self._active = None
        ids = sorted(a.updates)
        weights = fedavg([(a.updates[i].weights, a.updates[i].n_samples) for i in ids])
        self.global_weights = weights
        self.model_round = a.round_no
        self._result_payload = _MODEL.pack(a.round_no) + encode_weights(weights)
        self._result_resends = {}
        self._send_many(self._others, MsgType.RESULT, a.round_no, self._result_payload)
        preds = tuple(
            Prediction(i, a.updates[i].ttf_s, a.updates[i].uptime_s, a.updates[i].n_samples)
            for i in ids
        )
        result = RoundResult(
            round_no=a.round_no,
            weights=self._copy(weights),
            participants=tuple(ids),
            stragglers=tuple(sorted(a.expected - set(ids))),
            n_samples=sum(a.updates[i].n_samples for i in ids),
            predictions=preds,
            started_s=a.started_s,
            finished_s=now_s,
            resends=a.total_resends,
        )
        self.stats.rounds_completed += 1
        self._events.append(RoundCompleted(result))
        self._events.append(GlobalModelUpdated(a.round_no, self._copy(weights), now_s))

    # ------------------------------------------------------------------ everyone
    @staticmethod
    def _copy(weights: Weights) -> Weights:
        return [w.copy() for w in weights]

    def submit_update(
        self,
        weights: Sequence[npt.ArrayLike],
        n_samples: int,
        ttf_s: float,
        uptime_s: float,
        now_s: float,
        *,
        round_no: int | None = None,
    ) -> bool:
        """Answer the pending :class:`TrainRequested` with locally trained weights.

        Returns
        -------
        bool
            False if ``round_no`` names a round that is no longer the pending one (ignored).

        Raises
        ------
        NoTrainingRequestError
            No training request is pending.
        """
        if not self._train_pending:
            raise NoTrainingRequestError("no training request is pending")
        if round_no is not None and round_no != self._train_round:
            return False
        if n_samples <= 0:
            raise ValueError("n_samples must be positive (FedAvg weights updates by it)")
        arrays = [np.asarray(w, dtype=np.float32) for w in weights]
        if [a.shape for a in arrays] != [g.shape for g in self.global_weights]:
            raise ValueError("update shapes differ from the global model's")
        if not all(bool(np.all(np.isfinite(a))) for a in arrays):
            raise ValueError("update contains NaN or infinity")
        self._advance(now_s)
        r = self._train_round
        self._train_pending = False
        if self.is_leader and self._active is not None and self._active.round_no == r:
            self._active.updates[self.node_id] = _Update(arrays, int(n_samples), ttf_s, uptime_s)
            self._maybe_complete(now_s)
            return True
        payload = _UPDATE.pack(int(n_samples), float(ttf_s), float(uptime_s))
        payload += encode_weights(arrays)
        self._submitted = {r: payload}
        if self.leader is not None and not self.is_leader:
            self._send(self.leader, MsgType.UPDATE, r, payload)
        return True

    def broadcast_app(self, payload: bytes, now_s: float, tag: int = 0) -> None:
        """Send an application payload to every peer (chunked if needed)."""
        if not 0 <= tag <= 0xFFFF:
            raise ValueError("tag must be 0..65535")
        self._start_clock(now_s)
        self._app_seq = (self._app_seq + 1) & 0xFFFFFFFF
        self._send_many(self._others, MsgType.APP, self._app_seq, _APP.pack(tag) + payload)

    def _maybe_complete(self, now_s: float) -> None:
        a = self._active
        if a is not None and a.expected <= set(a.updates):
            self._aggregate(now_s)

    # ------------------------------------------------------------------ receive
    def receive(self, datagram: bytes, now_s: float) -> list[RoundEvent]:
        """Handle one datagram from a peer; bad datagrams are counted and dropped."""
        self._start_clock(now_s)
        msg = self.wire.decode(datagram, now_s)
        if msg is not None and msg.sender in self._others:
            self._last_heard[msg.sender] = now_s
            try:
                self._dispatch(msg, now_s)
            except (WireFormatError, struct.error, ValueError):
                self.stats.bad_payloads += 1
        elif msg is not None:
            self.stats.ignored += 1
        self._advance(now_s)
        return self._take()

    def _dispatch(self, msg: WireMessage, now_s: float) -> None:
        if msg.msg_type is MsgType.HEARTBEAT:
            self._on_heartbeat(msg, now_s)
        elif msg.msg_type is MsgType.MODEL:
            self._on_model(msg, now_s)
        elif msg.msg_type is MsgType.RESULT:
            self._on_result(msg, now_s)
        elif msg.msg_type is MsgType.UPDATE:
            self._on_update(msg, now_s)
        elif msg.msg_type is MsgType.NACK:
            self._on_nack(msg)
        elif msg.msg_type is MsgType.POLL:
            self._on_poll(msg)
        elif msg.msg_type is MsgType.APP:
            (tag,) = _APP.unpack_from(msg.payload, 0)
            self._events.append(AppMessage(msg.sender, tag, msg.payload[_APP.size :], now_s))

    def _on_claim(self, claimant: int, now_s: float) -> None:
        """``claimant`` says it leads: adopt it if we have none, or if it is a lower id."""
        if self.leader is None:
            self._set_leader(claimant, f"joined, {claimant} leads", now_s)
        elif claimant != self.leader:
            leader_live = self.is_leader or self.leader in self.live_nodes(now_s)
            if not leader_live or claimant < self.leader:
                self._set_leader(claimant, f"{claimant} claims the lead", now_s)

    def _on_heartbeat(self, msg: WireMessage, now_s: float) -> None:
        leader, model_round, working, submitted, seen = _HB.unpack(msg.payload)
        self._round_seen = max(self._round_seen, working, seen, model_round)
        self._peer_model_round[msg.sender] = model_round
        self._peer_working_round[msg.sender] = working
        self._peer_submitted_round[msg.sender] = submitted
        if leader == msg.sender:
            self._on_claim(msg.sender, now_s)
        if self.is_leader and self._result_payload is not None and model_round < self.model_round:
            cfg = self.config
            r, count, last = self._result_resends.get(msg.sender, (self.model_round, 0, -math.inf))
            if r != self.model_round:
                count, last = 0, -math.inf
            if count < cfg.max_resends and now_s - last >= cfg.resend_interval_s:
                self._result_resends[msg.sender] = (self.model_round, count + 1, now_s)
                self.stats.result_resends += 1
                self._send(msg.sender, MsgType.RESULT, self.model_round, self._result_payload)

    def _from_leader(self, msg: WireMessage, now_s: float) -> bool:
        if msg.sender != self.leader:
            self._on_claim(msg.sender, now_s)
            if msg.sender != self.leader:
                self.stats.ignored += 1
                return False
        return True

    def _on_result(self, msg: WireMessage, now_s: float) -> None:
        if not self._from_leader(msg, now_s):
            return
        if msg.round_no > self.model_round:
            weights = decode_weights(msg.payload[_MODEL.size :])
            self.global_weights = weights
            self.model_round = msg.round_no
            self._round_seen = max(self._round_seen, msg.round_no)
            self._events.append(GlobalModelUpdated(msg.round_no, self._copy(weights), now_s))

    def _on_poll(self, msg: WireMessage) -> None:
        if msg.sender == self.leader and msg.round_no in self._submitted:
            self.stats.update_resends += 1
            self._send(msg.sender, MsgType.UPDATE, msg.round_no, self._submitted[msg.round_no])

    def _on_model(self, msg: WireMessage, now_s: float) -> None:
        (model_round,) = _MODEL.unpack_from(msg.payload, 0)
        if not self._from_leader(msg, now_s):
            return
        r = msg.round_no
        self._round_seen = max(self._round_seen, r)
        if r > self._train_round:
            weights = decode_weights(msg.payload[_MODEL.size :])
            if model_round >= self.model_round:
                self.global_weights = weights
                self.model_round = model_round
            self._train_round = r
            self._train_pending = True
            self._submitted = {}
            self._events.append(TrainRequested(r, self._copy(weights), msg.sender, now_s))
        elif r == self._train_round and r in self._submitted:
            # the leader has not got our update: send it again
            self.stats.update_resends += 1
            self._send(msg.sender, MsgType.UPDATE, r, self._submitted[r])

    def _on_update(self, msg: WireMessage, now_s: float) -> None:
        a = self._active
        if not self.is_leader or a is None or msg.round_no != a.round_no:
            self.stats.late_updates += 1
            return
        if msg.sender in a.updates:
            return
        n, ttf_s, uptime_s = _UPDATE.unpack_from(msg.payload, 0)
        weights = decode_weights(msg.payload[_UPDATE.size :])
        shapes = [w.shape for w in self.global_weights]
        finite = all(bool(np.all(np.isfinite(w))) for w in weights)
        if [w.shape for w in weights] != shapes or n <= 0 or not finite:
            self.stats.bad_payloads += 1
            return
        a.updates[msg.sender] = _Update(weights, int(n), float(ttf_s), float(uptime_s))
        a.expected.add(msg.sender)
        self._maybe_complete(now_s)
