"""Replay protection across restarts: captured datagrams replayed to a restarted node."""

from __future__ import annotations

import pytest

from companion.fl.replay import MemoryReplayStore, ReplayState, begin_boot, boot_of, epoch_of
from companion.fl.round import RoundNode
from companion.fl.wire import HEADER, MsgType, WireCodec
from tests.companion.fl.netsim import KEY, initial_weights, make_config

WALL_S = 1_800_000_000.0


def _node(node_id: int, store: MemoryReplayStore, wall_s: float = WALL_S) -> RoundNode:
    state = begin_boot(store.load(), wall_s)
    store.save(state)  # written before the first datagram goes out
    return RoundNode(
        make_config(node_id, 2), initial_weights(), replay=state, on_replay_state=store.save
    )


def _pump(nodes: dict[int, RoundNode], t0_s: float, t1_s: float, log: list[bytes]) -> float:
    """Exchange datagrams every 10 ms; ``log`` keeps what node 1 sent to node 2."""
    t = t0_s
    while t < t1_s:
        for nid, node in list(nodes.items()):
            for dest, d in node.datagrams_to_send(t):
                if nid == 1 and dest == 2:
                    log.append(d)
                if dest in nodes:
                    nodes[dest].receive(d, t)
        t += 0.01
    return t


def test_begin_boot_moves_forward_and_keeps_peers() -> None:
    first = begin_boot(None, WALL_S)
    assert boot_of(first.epoch) == int(WALL_S)
    again = begin_boot(ReplayState(first.epoch, {2: 5}), WALL_S - 100.0)  # clock went back
    assert boot_of(again.epoch) == int(WALL_S) + 1 and dict(again.peers) == {2: 5}


def test_replay_to_a_restarted_receiver_is_rejected_and_counted() -> None:
    s1, s2 = MemoryReplayStore(), MemoryReplayStore()
    nodes = {1: _node(1, s1), 2: _node(2, s2)}
    captured: list[bytes] = []
    t = _pump(nodes, 0.0, 3.0, captured)
    assert nodes[2].leader == nodes[1].leader is not None and captured
    assert nodes[2].wire.stats.stale_epoch == 0
    # the receiver restarts from its persisted state; the attacker replays everything
    nodes[2] = _node(2, s2, WALL_S + 10.0)
    for d in captured:
        nodes[2].receive(d, t)
    st = nodes[2].wire.stats
    assert st.accepted == 0 and st.stale_epoch == len(captured)
    # node 1 hears node 2's new boot, moves to a new generation and is heard again
    t = _pump(nodes, t, t + 2.0, [])
    assert nodes[2].wire.stats.accepted > 0 and nodes[1].wire.stats.epoch_bumps >= 1
    assert nodes[2].leader == nodes[1].leader
    stale, accepted = nodes[2].wire.stats.stale_epoch, nodes[2].wire.stats.accepted
    for d in captured:  # still refused once the link is back
        nodes[2].receive(d, t)
    assert nodes[2].wire.stats.stale_epoch == stale + len(captured)
    assert nodes[2].wire.stats.accepted == accepted


def test_restarted_sender_is_accepted_and_its_old_datagrams_are_not() -> None:
    s1, s2 = MemoryReplayStore(), MemoryReplayStore()
    nodes = {1: _node(1, s1), 2: _node(2, s2)}
    captured: list[bytes] = []
    t = _pump(nodes, 0.0, 3.0, captured)
    before = nodes[2].wire.stats.accepted
    nodes[1] = _node(1, s1, WALL_S + 10.0)  # same wall second or later: boot still advances
    t = _pump(nodes, t, t + 2.0, [])
    assert nodes[2].wire.stats.accepted > before
    assert boot_of(s2.state.peers[1]) == boot_of(nodes[1].wire.epoch)  # type: ignore[union-attr]
    stale = nodes[2].wire.stats.stale_epoch
    for d in captured:
        nodes[2].receive(d, t)
    assert nodes[2].wire.stats.stale_epoch == stale + len(captured)


def test_new_epoch_is_persisted_before_it_is_accepted() -> None:
    saved: list[ReplayState] = []

    def save(state: ReplayState) -> None:
        saved.append(state)

    a = WireCodec(7, 1, KEY, replay=ReplayState(epoch_of(100)))
    b = WireCodec(7, 2, KEY, replay=ReplayState(epoch_of(50)), on_replay_state=save)
    (d,) = a.encode(MsgType.HEARTBEAT, 0, b"x")
    assert b.decode(d, 0.0) is not None
    assert saved and saved[-1].peers[1] == epoch_of(100)
    assert b.epoch == epoch_of(50, 1)  # a new boot heard: b moved to its next generation


def test_failed_persist_drops_the_datagram() -> None:
    def broken(state: ReplayState) -> None:
        raise OSError(28, "No space left on device")

    a = WireCodec(7, 1, KEY)
    b = WireCodec(7, 2, KEY, on_replay_state=broken)
    (d,) = a.encode(MsgType.HEARTBEAT, 0, b"x")
    assert b.decode(d, 0.0) is None and b.stats.persist_failed == 1
    assert b.replay_state.peers == {}


def test_old_wire_version_is_refused_and_counted() -> None:
    a, b = WireCodec(7, 1, KEY), WireCodec(7, 2, KEY)
    (d,) = a.encode(MsgType.HEARTBEAT, 0, b"x")
    old = bytearray(d)
    old[2] = 2  # version 2: no epoch field
    assert b.decode(bytes(old), 0.0) is None and b.stats.bad_version == 1
    assert HEADER.size == 36


@pytest.mark.parametrize("epoch", [-1, 1 << 64])
def test_state_rejects_epochs_outside_64_bits(epoch: int) -> None:
    with pytest.raises(ValueError, match="64 bits"):
        ReplayState(epoch)
