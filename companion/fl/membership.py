"""Who is in the swarm and who leads it: liveness and leader election (pure, time passed in).

A node that has not heard its leader for ``leader_timeout_s`` picks the lowest id among the live
nodes (heard within ``peer_timeout_s``, itself included), without the old leader. A new node
first listens for ``join_wait_s`` and adopts a leader it hears claim the role; if two nodes both
claim, the lower id wins. With the same view every node therefore chooses the same leader.

Examples
--------
>>> m = Membership(2, (1, 2, 3), leader_timeout_s=3.0, peer_timeout_s=3.0, join_wait_s=2.0)
>>> m.start(0.0)
>>> m.heard(3, 0.5)
>>> m.check(2.0).new_leader  # nobody claimed within the join wait: the lowest live id
2
>>> m.on_claim(1, 2.5).reason  # a lower id claims the lead
'1 claims the lead'
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.fl.events import LeaderChanged


class Membership:
    """Liveness of the peers and the leader this node follows.

    Parameters
    ----------
    node_id : int
        This node.
    peers : sequence of int
        Every node of the swarm (this one included).
    leader_timeout_s, peer_timeout_s, join_wait_s : float
        See the module docstring.
    """

    def __init__(
        self,
        node_id: int,
        peers: Sequence[int],
        *,
        leader_timeout_s: float,
        peer_timeout_s: float,
        join_wait_s: float,
    ) -> None:
        self.node_id = node_id
        self.others = tuple(sorted(p for p in set(peers) if p != node_id))
        self.leader_timeout_s = leader_timeout_s
        self.peer_timeout_s = peer_timeout_s
        self.join_wait_s = join_wait_s
        self.leader: int | None = None
        self.t0_s: float | None = None
        self.last_heard: dict[int, float] = {}

    @property
    def is_leader(self) -> bool:
        """True when this node leads."""
        return self.leader == self.node_id

    def start(self, now_s: float) -> None:
        """Start the join wait at the first call (later calls do nothing)."""
        if self.t0_s is None:
            self.t0_s = now_s

    def heard(self, peer: int, now_s: float) -> None:
        """An authenticated datagram from ``peer`` arrived."""
        self.last_heard[peer] = now_s

    def live_nodes(self, now_s: float) -> set[int]:
        """Nodes heard within ``peer_timeout_s``, plus this one."""
        t = self.peer_timeout_s
        live = {p for p, at in self.last_heard.items() if now_s - at <= t}
        live.add(self.node_id)
        return live

    def next_timer_s(self) -> float | None:
        """When :meth:`check` may next change the leader (``None``: nothing pending)."""
        if self.t0_s is not None and self.leader is None:
            return self.t0_s + self.join_wait_s
        if self.leader is not None and not self.is_leader:
            heard = self.last_heard.get(self.leader, self.t0_s or 0.0)
            return heard + self.leader_timeout_s
        return None

    def _set(self, new: int, reason: str, now_s: float) -> LeaderChanged | None:
        old = self.leader
        if old == new:
            return None
        self.leader = new
        return LeaderChanged(old, new, new == self.node_id, reason, now_s)

    def check(self, now_s: float) -> LeaderChanged | None:
        """Elect after the join wait; replace a leader silent for ``leader_timeout_s``."""
        self.start(now_s)
        assert self.t0_s is not None
        if self.leader is None:
            if now_s - self.t0_s >= self.join_wait_s:
                return self._set(min(self.live_nodes(now_s)), "election", now_s)
            return None
        if self.is_leader:
            return None
        heard = self.last_heard.get(self.leader, self.t0_s)
        if now_s - heard >= self.leader_timeout_s:
            dead = self.leader
            candidates = self.live_nodes(now_s) - {dead}
            return self._set(min(candidates), f"leader {dead} silent", now_s)
        return None

    def on_claim(self, claimant: int, now_s: float) -> LeaderChanged | None:
        """``claimant`` says it leads: adopt it if we have none, or if it is a lower id."""
        if self.leader is None:
            return self._set(claimant, f"joined, {claimant} leads", now_s)
        if claimant != self.leader:
            leader_live = self.is_leader or self.leader in self.live_nodes(now_s)
            if not leader_live or claimant < self.leader:
                return self._set(claimant, f"{claimant} claims the lead", now_s)
        return None
