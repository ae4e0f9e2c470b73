"""An in-memory, event-driven network of RoundNodes with loss, duplication and reordering."""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from companion.fl.round import (
    RoundConfig,
    RoundEvent,
    RoundNode,
    TrainRequested,
    Weights,
)

KEY = b"swarm-key-0123456789abcdef-ABCDEF"
SHAPES = [(40, 20), (20,), (5,)]  # 3.3 KB: three datagrams per model


def initial_weights() -> Weights:
    return [np.zeros(s, dtype=np.float32) for s in SHAPES]


def local_update(node_id: int, round_no: int, base: Weights) -> Weights:
    """A deterministic "trained" model per node and round."""
    rng = np.random.default_rng(node_id * 1000 + round_no)
    return [(b + rng.normal(size=b.shape)).astype(np.float32) for b in base]


def n_samples_of(node_id: int) -> int:
    return 100 * node_id + 7


def make_config(node_id: int, n: int, **kw: float | int) -> RoundConfig:
    return RoundConfig(
        node_id=node_id,
        peers=tuple(range(1, n + 1)),
        swarm_id=42,
        key=KEY,
        counter_start=int(kw.pop("counter_start", 1)),
        **kw,  # type: ignore[arg-type]
    )


@dataclass
class Net:
    """Delivers datagrams between nodes with seeded impairments; nodes "train" on request."""

    nodes: dict[int, RoundNode]
    loss: float = 0.0
    dup: float = 0.0
    jitter_s: float = 0.0
    latency_s: float = 0.002
    train_delay_s: float = 0.2
    seed: int = 0
    now_s: float = 0.0
    down: set[int] = field(default_factory=set)
    no_train: set[int] = field(default_factory=set)
    events: list[tuple[float, int, RoundEvent]] = field(default_factory=list)
    submitted: dict[tuple[int, int], tuple[Weights, int]] = field(default_factory=dict)
    bases: dict[tuple[int, int], Weights] = field(default_factory=dict)
    on_event: Callable[[Net, int, RoundEvent], None] | None = None
    delivered: int = 0
    log: list[tuple[int, bytes]] = field(default_factory=list)
    dropped: int = 0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        self._q: list[tuple[float, int, int, bytes]] = []
        self._train: list[tuple[float, int, int, int]] = []
        self._seq = 0

    def inject(self, dest: int, data: bytes) -> None:
        """Put a datagram on the wire (e.g. a forged one)."""
        self._seq += 1
        heapq.heappush(self._q, (self.now_s + self.latency_s, self._seq, dest, data))

    def _enqueue(self, dest: int, data: bytes) -> None:
        self.log.append((dest, data))
        if self.rng.random() < self.loss:
            self.dropped += 1
            return
        copies = 2 if self.rng.random() < self.dup else 1
        for _ in range(copies):
            self._seq += 1
            delay = self.latency_s + self.rng.random() * self.jitter_s
            heapq.heappush(self._q, (self.now_s + delay, self._seq, dest, data))

    def _handle(self, node_id: int, events: list[RoundEvent]) -> None:
        for ev in events:
            self.events.append((self.now_s, node_id, ev))
            if isinstance(ev, TrainRequested) and node_id not in self.no_train:
                self._seq += 1
                heapq.heappush(
                    self._train,
                    (self.now_s + self.train_delay_s, self._seq, node_id, ev.round_no),
                )
            if self.on_event is not None:
                self.on_event(self, node_id, ev)
        # keep training inputs per (node, round) for checking the aggregate
        for ev in events:
            if isinstance(ev, TrainRequested):
                self.bases[(node_id, ev.round_no)] = ev.weights

    def _flush(self) -> None:
        for nid, node in self.nodes.items():
            if nid in self.down:
                continue
            for dest, data in node.datagrams_to_send(self.now_s):
                if dest in self.nodes:
                    self._enqueue(dest, data)

    def start_round(self, node_id: int) -> int:
        node = self.nodes[node_id]
        r = node.start_round(self.now_s)
        self._handle(node_id, node.handle_timer(self.now_s))
        self._flush()
        return r

    def run(self, until_s: float, stop: Callable[[Net], bool] | None = None) -> None:
        """Advance simulated time to ``until_s`` (or until ``stop`` returns True)."""
        guard = 0
        while self.now_s < until_s:
            guard += 1
            assert guard < 500_000, "simulation did not progress"
            nxt = until_s
            if self._q:
                nxt = min(nxt, self._q[0][0])
            if self._train:
                nxt = min(nxt, self._train[0][0])
            for nid, node in self.nodes.items():
                if nid not in self.down:
                    t = node.get_timer()
                    if t is not None:
                        nxt = min(nxt, t)
            self.now_s = max(self.now_s, nxt)
            while self._q and self._q[0][0] <= self.now_s:
                _, _, dest, data = heapq.heappop(self._q)
                if dest in self.down:
                    continue
                self.delivered += 1
                self._handle(dest, self.nodes[dest].receive(data, self.now_s))
            while self._train and self._train[0][0] <= self.now_s:
                _, _, nid, r = heapq.heappop(self._train)
                if nid in self.down:
                    continue
                base = self.bases[(nid, r)]
                w = local_update(nid, r, base)
                n = n_samples_of(nid)
                node = self.nodes[nid]
                if node.submit_update(w, n, self.now_s, round_no=r):
                    self.submitted[(nid, r)] = (w, n)
                self._handle(nid, self.nodes[nid].handle_timer(self.now_s))
            for nid, node in self.nodes.items():
                if nid in self.down:
                    continue
                t = node.get_timer()
                if t is not None and t <= self.now_s:
                    self._handle(nid, node.handle_timer(self.now_s))
            self._flush()
            if stop is not None and stop(self):
                return
            if nxt >= until_s and self.now_s >= until_s:
                break

    def of_type(self, kind: type, node_id: int | None = None) -> list[RoundEvent]:
        return [
            e
            for _, n, e in self.events
            if isinstance(e, kind) and (node_id is None or n == node_id)
        ]


def make_net(n: int = 5, **net_kw: float | int) -> Net:
    cfg_keys = {
        "round_deadline_s",
        "max_resends",
        "resend_interval_s",
        "leader_timeout_s",
        "peer_timeout_s",
        "join_wait_s",
        "quorum_fraction",
        "heartbeat_interval_s",
    }
    cfg_kw = {k: net_kw.pop(k) for k in list(net_kw) if k in cfg_keys}
    nodes = {i: RoundNode(make_config(i, n, **cfg_kw), initial_weights()) for i in range(1, n + 1)}
    return Net(nodes, **net_kw)  # type: ignore[arg-type]
