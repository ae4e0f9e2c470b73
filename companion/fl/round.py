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
  call ``node.submit_update(weights, n_samples, now_s)``.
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

Lost chunks are re-sent selectively (:mod:`companion.fl.transfer`); the leader is elected and
replaced as :mod:`companion.fl.membership` describes; payload layouts are
:mod:`companion.fl.messages`.

Client selection, quorum and aggregation are the strategy's
(:class:`companion.fl.strategy.FedAvgStrategy`, the very class of the offline experiments): the
leader asks it for the round's clients (the live nodes), aggregates through it, and the quorum
at the deadline is its :meth:`~companion.fl.strategy.FedAvgStrategy.quorum` (``quorum_fraction``
of the expected participants, at least one).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from companion.fl.aggregate import ClientUpdate
from companion.fl.aggregate import fedavg as aggregate_fedavg
from companion.fl.events import (
    AppMessage,
    GlobalModelUpdated,
    LeaderChanged,
    NotLeaderError,
    NoTrainingRequestError,
    RoundCompleted,
    RoundError,
    RoundEvent,
    RoundFailed,
    RoundInProgressError,
    RoundResult,
    TrainRequested,
)
from companion.fl.membership import Membership
from companion.fl.messages import (
    Heartbeat,
    Weights,
    model_round_of,
    model_weights,
    pack_app,
    pack_model,
    pack_update,
    unpack_app,
    unpack_update,
)
from companion.fl.replay import ReplayState
from companion.fl.strategy import FedAvgStrategy, FitResult
from companion.fl.transfer import ReliableTransfer
from companion.fl.wire import MsgType, WireCodec, WireFormatError, WireMessage

__all__ = [
    "AppMessage",
    "GlobalModelUpdated",
    "LeaderChanged",
    "NoTrainingRequestError",
    "NotLeaderError",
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
    "live_strategy",
]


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
        Fraction of the expected participants needed at the deadline (at least one); the
        strategy's ``quorum_fraction`` (:func:`live_strategy`).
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
    nack_delay_s, max_nacks : float, int
        Selective re-sends of lost chunks (:mod:`companion.fl.transfer`).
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


def live_strategy(config: RoundConfig, initial_weights: Sequence[npt.ArrayLike]) -> FedAvgStrategy:
    """The strategy a live node aggregates with: FedAvg, at least one client, the config's quorum.

    The companion trains with its own epochs on :class:`TrainRequested`, so the strategy's
    ``local_epochs`` (1) only counts rounds here.
    """
    return FedAvgStrategy(
        [np.asarray(w, dtype=np.float64) for w in initial_weights],
        local_epochs=1,
        min_fit_clients=1,
        quorum_fraction=config.quorum_fraction,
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
    strategy : FedAvgStrategy, optional
        Client selection, quorum and aggregation while this node leads; default
        :func:`live_strategy` of ``config``.
    replay, on_replay_state : ReplayState, callable, optional
        Replay protection across restarts (:mod:`companion.fl.replay`): this boot's state
        (:func:`~companion.fl.replay.begin_boot` of what the last run saved, saved already)
        and the durable save called before a new epoch is used or accepted.
    """

    def __init__(
        self,
        config: RoundConfig,
        initial_weights: Sequence[npt.ArrayLike],
        *,
        strategy: FedAvgStrategy | None = None,
        replay: ReplayState | None = None,
        on_replay_state: Callable[[ReplayState], None] | None = None,
    ) -> None:
        self.config = config
        self.wire = WireCodec(
            config.swarm_id,
            config.node_id,
            config.key,
            counter_start=config.counter_start,
            replay=replay,
            on_replay_state=on_replay_state,
        )
        self._stats = RoundStats()
        self.global_weights: Weights = [np.asarray(w, dtype=np.float32) for w in initial_weights]
        self.strategy = strategy if strategy is not None else live_strategy(config, initial_weights)
        self.model_round = 0
        self.members = Membership(
            config.node_id,
            config.peers,
            leader_timeout_s=config.leader_timeout_s,
            peer_timeout_s=config.peer_timeout_s,
            join_wait_s=config.join_wait_s,
        )
        self._others = self.members.others
        self.transfer = ReliableTransfer(
            self.wire, self._others, nack_delay_s=config.nack_delay_s, max_nacks=config.max_nacks
        )
        self._peer_model_round: dict[int, int] = {}
        self._peer_working_round: dict[int, int] = {}
        self._peer_submitted_round: dict[int, int] = {}
        self._app_seq = 0
        self._round_seen = 0
        self._next_hb_s = 0.0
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
    def leader(self) -> int | None:
        """The leader this node follows (``None`` before the first election)."""
        return self.members.leader

    @property
    def is_leader(self) -> bool:
        """True when this node leads."""
        return self.members.is_leader

    @property
    def round_active(self) -> bool:
        """Leader: a round is collecting updates."""
        return self._active is not None

    @property
    def stats(self) -> RoundStats:
        """A snapshot of the round counters (chunk re-sends from :attr:`transfer` included)."""
        t = self.transfer
        return replace(
            self._stats,
            nacks_sent=t.nacks_sent,
            chunks_resent=t.chunks_resent,
            bad_payloads=self._stats.bad_payloads + t.bad_nacks,
        )

    def live_nodes(self, now_s: float) -> set[int]:
        """Nodes heard within ``peer_timeout_s``, plus this one."""
        return self.members.live_nodes(now_s)

    # ------------------------------------------------------------------ plumbing
    def _start_clock(self, now_s: float) -> None:
        if self.members.t0_s is None:
            self.members.start(now_s)
            self._next_hb_s = now_s

    def _take(self) -> list[RoundEvent]:
        ev, self._events = self._events, []
        return ev

    def datagrams_to_send(self, now_s: float) -> list[tuple[int, bytes]]:
        """``(peer id, datagram)`` pairs to transmit now (runs due timers first)."""
        self._advance(now_s)
        return self.transfer.take()

    def handle_timer(self, now_s: float) -> list[RoundEvent]:
        """Heartbeats, re-sends, deadlines and leader checks that are due."""
        self._advance(now_s)
        return self._take()

    def get_timer(self) -> float | None:
        """Absolute time of the next timer."""
        times = [self._next_hb_s]
        member = self.members.next_timer_s()
        if member is not None:
            times.append(member)
        if self._active is not None:
            times.append(min(self._active.deadline_s, self._active.next_resend_s))
        nack = self.transfer.next_nack_s()
        if nack is not None:
            times.append(nack)
        return min(times)

    # ------------------------------------------------------------------ timers
    def _advance(self, now_s: float) -> None:
        self._start_clock(now_s)
        self._leader_event(self.members.check(now_s))
        if self._active is not None:
            self._leader_timers(now_s)
        self.transfer.send_nacks(now_s)
        if now_s >= self._next_hb_s:
            self._heartbeat()
            self._next_hb_s += self.config.heartbeat_interval_s
            if self._next_hb_s <= now_s:
                self._next_hb_s = now_s + self.config.heartbeat_interval_s

    def _heartbeat(self) -> None:
        working = self._active.round_no if self._active is not None else self._train_round
        submitted = max(self._submitted, default=0)
        hb = Heartbeat(self.leader or 0, self.model_round, working, submitted, self._round_seen)
        self.transfer.send_many(self._others, MsgType.HEARTBEAT, self.model_round, hb.pack())

    def _leader_event(self, change: LeaderChanged | None) -> None:
        """Record a change of leader; a leader that steps down fails its running round."""
        if change is None:
            return
        if change.old_leader == self.config.node_id and self._active is not None:
            a = self._active
            self._active = None
            self._stats.rounds_failed += 1
            self._events.append(
                RoundFailed(a.round_no, "stepped down", tuple(sorted(a.updates)), (), change.at_s)
            )
        self._stats.leader_changes += 1
        self._events.append(change)

    def _leader_timers(self, now_s: float) -> None:
        a = self._active
        assert a is not None
        cfg = self.config
        if now_s >= a.deadline_s:
            self._aggregate(now_s)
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
                    self._stats.polls += 1
                    self.transfer.send(peer, MsgType.POLL, a.round_no, b"")
                else:
                    self._stats.model_resends += 1
                    self.transfer.send(peer, MsgType.MODEL, a.round_no, a.model_payload)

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
        payload = pack_model(self.model_round, self.global_weights)
        available = sorted((self.live_nodes(now_s) & set(cfg.peers)) | {cfg.node_id})
        instructions = self.strategy.configure_round(
            [str(p) for p in available],
            round_id=round_no,
            weights=[w.astype(np.float64) for w in self.global_weights],
        )
        expected = {int(ins.client_id) for ins in instructions} | {cfg.node_id}
        self._active = _ActiveRound(
            round_no,
            now_s,
            now_s + cfg.round_deadline_s,
            expected,
            payload,
            next_resend_s=now_s + cfg.resend_interval_s,
        )
        self._stats.rounds_started += 1
        self.transfer.send_many(sorted(expected - {cfg.node_id}), MsgType.MODEL, round_no, payload)
        self._train_round = round_no
        self._train_pending = True
        self._events.append(
            TrainRequested(round_no, self._copy(self.global_weights), cfg.node_id, now_s)
        )
        return round_no

    def _aggregate(self, now_s: float) -> None:
        """Close the active round through the strategy: aggregate, or fail without a quorum."""
        a = self._active
        assert a is not None
        self._active = None
        ids = sorted(a.updates)
        results = [
            FitResult(
                a.round_no,
                str(i),
                [w.astype(np.float64) for w in a.updates[i].weights],
                float(a.updates[i].n_samples),
            )
            for i in ids
        ]
        outcome = self.strategy.aggregate(results)
        if not outcome.aggregated:
            quorum = self.strategy.quorum(len(a.expected))
            self._stats.rounds_failed += 1
            self._events.append(
                RoundFailed(
                    a.round_no,
                    f"only {len(a.updates)} of {len(a.expected)} updates (quorum {quorum})",
                    tuple(ids),
                    tuple(sorted(a.expected - set(a.updates))),
                    now_s,
                )
            )
            return
        used = sorted(int(c) for c in outcome.used)
        weights = [w.astype(np.float32) for w in self.strategy.weights]
        self.global_weights = weights
        self.model_round = a.round_no
        self._result_payload = pack_model(a.round_no, weights)
        self._result_resends = {}
        self.transfer.send_many(self._others, MsgType.RESULT, a.round_no, self._result_payload)
        result = RoundResult(
            round_no=a.round_no,
            weights=self._copy(weights),
            participants=tuple(used),
            stragglers=tuple(sorted(a.expected - set(used))),
            n_samples=sum(a.updates[i].n_samples for i in used),
            started_s=a.started_s,
            finished_s=now_s,
            resends=a.total_resends,
        )
        self._stats.rounds_completed += 1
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
            self._active.updates[self.node_id] = _Update(arrays, int(n_samples))
            self._maybe_complete(now_s)
            return True
        payload = pack_update(int(n_samples), arrays)
        self._submitted = {r: payload}
        if self.leader is not None and not self.is_leader:
            self.transfer.send(self.leader, MsgType.UPDATE, r, payload)
        return True

    def broadcast_app(self, payload: bytes, now_s: float, tag: int = 0) -> None:
        """Send an application payload to every peer (chunked if needed)."""
        if not 0 <= tag <= 0xFFFF:
            raise ValueError("tag must be 0..65535")
        self._start_clock(now_s)
        self._app_seq = (self._app_seq + 1) & 0xFFFFFFFF
        self.transfer.send_many(self._others, MsgType.APP, self._app_seq, pack_app(tag, payload))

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
            self.members.heard(msg.sender, now_s)
            try:
                self._dispatch(msg, now_s)
            except (WireFormatError, struct.error, ValueError):
                self._stats.bad_payloads += 1
        elif msg is not None:
            self._stats.ignored += 1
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
            self.transfer.on_nack(msg)
        elif msg.msg_type is MsgType.POLL:
            self._on_poll(msg)
        elif msg.msg_type is MsgType.APP:
            tag, body = unpack_app(msg.payload)
            self._events.append(AppMessage(msg.sender, tag, body, now_s))

    def _on_heartbeat(self, msg: WireMessage, now_s: float) -> None:
        hb = Heartbeat.unpack(msg.payload)
        self._round_seen = max(self._round_seen, hb.working_round, hb.highest_round, hb.model_round)
        self._peer_model_round[msg.sender] = hb.model_round
        self._peer_working_round[msg.sender] = hb.working_round
        self._peer_submitted_round[msg.sender] = hb.submitted_round
        if hb.leader == msg.sender:
            self._leader_event(self.members.on_claim(msg.sender, now_s))
        stale = hb.model_round < self.model_round
        if self.is_leader and self._result_payload is not None and stale:
            cfg = self.config
            r, count, last = self._result_resends.get(msg.sender, (self.model_round, 0, -math.inf))
            if r != self.model_round:
                count, last = 0, -math.inf
            if count < cfg.max_resends and now_s - last >= cfg.resend_interval_s:
                self._result_resends[msg.sender] = (self.model_round, count + 1, now_s)
                self._stats.result_resends += 1
                self.transfer.send(
                    msg.sender, MsgType.RESULT, self.model_round, self._result_payload
                )

    def _from_leader(self, msg: WireMessage, now_s: float) -> bool:
        if msg.sender != self.leader:
            self._leader_event(self.members.on_claim(msg.sender, now_s))
            if msg.sender != self.leader:
                self._stats.ignored += 1
                return False
        return True

    def _on_result(self, msg: WireMessage, now_s: float) -> None:
        if not self._from_leader(msg, now_s):
            return
        if msg.round_no > self.model_round:
            weights = model_weights(msg.payload)
            self.global_weights = weights
            self.model_round = msg.round_no
            self._round_seen = max(self._round_seen, msg.round_no)
            self._events.append(GlobalModelUpdated(msg.round_no, self._copy(weights), now_s))

    def _on_poll(self, msg: WireMessage) -> None:
        if msg.sender == self.leader and msg.round_no in self._submitted:
            self._stats.update_resends += 1
            self.transfer.send(
                msg.sender, MsgType.UPDATE, msg.round_no, self._submitted[msg.round_no]
            )

    def _on_model(self, msg: WireMessage, now_s: float) -> None:
        model_round = model_round_of(msg.payload)
        if not self._from_leader(msg, now_s):
            return
        r = msg.round_no
        self._round_seen = max(self._round_seen, r)
        if r > self._train_round:
            weights = model_weights(msg.payload)
            if model_round >= self.model_round:
                self.global_weights = weights
                self.model_round = model_round
            self._train_round = r
            self._train_pending = True
            self._submitted = {}
            self._events.append(TrainRequested(r, self._copy(weights), msg.sender, now_s))
        elif r == self._train_round and r in self._submitted:
            # the leader has not got our update: send it again
            self._stats.update_resends += 1
            self.transfer.send(msg.sender, MsgType.UPDATE, r, self._submitted[r])

    def _on_update(self, msg: WireMessage, now_s: float) -> None:
        a = self._active
        if not self.is_leader or a is None or msg.round_no != a.round_no:
            self._stats.late_updates += 1
            return
        if msg.sender in a.updates:
            return
        n, weights = unpack_update(msg.payload)
        shapes = [w.shape for w in self.global_weights]
        finite = all(bool(np.all(np.isfinite(w))) for w in weights)
        if [w.shape for w in weights] != shapes or n <= 0 or not finite:
            self._stats.bad_payloads += 1
            return
        a.updates[msg.sender] = _Update(weights, n)
        a.expected.add(msg.sender)
        self.strategy.admit(str(msg.sender))
        self._maybe_complete(now_s)
