"""The federated round machine over an in-memory network: loss, kills, leader takeover."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.fl.round import (
    AppMessage,
    GlobalModelUpdated,
    LeaderChanged,
    NotLeaderError,
    NoTrainingRequestError,
    RoundCompleted,
    RoundFailed,
    RoundInProgressError,
    RoundNode,
    fedavg,
)
from companion.fl.wire import MsgType, WireCodec
from tests.companion.fl.netsim import Net, initial_weights, make_config, make_net


def _expected_aggregate(net: Net, round_no: int, participants: tuple[int, ...]) -> list[np.ndarray]:
    """Independent FedAvg over what the participants submitted."""
    ups = [net.submitted[(p, round_no)] for p in participants]
    total = sum(n for _, n in ups)
    return [
        sum(w[i].astype(np.float64) * n for w, n in ups) / total  # type: ignore[misc]
        for i in range(len(ups[0][0]))
    ]


def _completed(net: Net) -> list[RoundCompleted]:
    return [e for e in net.of_type(RoundCompleted) if isinstance(e, RoundCompleted)]


def _assert_correct(net: Net, done: RoundCompleted) -> None:
    r = done.result
    exp = _expected_aggregate(net, r.round_no, r.participants)
    for got, want in zip(r.weights, exp, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    assert r.n_samples == sum(net.submitted[(p, r.round_no)][1] for p in r.participants)


def _elect(net: Net) -> None:
    net.run(3.0)
    assert all(n.leader == 1 for n in net.nodes.values())


def test_fedavg_pure_function() -> None:
    a = [np.array([1.0, 2.0], np.float32)]
    b = [np.array([3.0, 6.0], np.float32)]
    out = fedavg([(a, 1), (b, 3)])
    np.testing.assert_allclose(out[0], [2.5, 5.0])
    assert out[0].dtype == np.float32
    with pytest.raises(ValueError):
        fedavg([])
    with pytest.raises(ValueError):
        fedavg([(a, 0)])
    with pytest.raises(ValueError):
        fedavg([(a, 1), ([np.zeros(3, np.float32)], 1)])


def test_election_then_clean_round_everyone_gets_the_aggregate() -> None:
    net = make_net(5)
    _elect(net)
    r = net.start_round(1)
    net.run(10.0, stop=lambda n: bool(_completed(n)))
    (done,) = _completed(net)
    assert done.result.round_no == r
    assert done.result.participants == (1, 2, 3, 4, 5) and done.result.stragglers == ()
    _assert_correct(net, done)
    net.run(net.now_s + 1.0)
    for node in net.nodes.values():
        assert node.model_round == r
        for got, want in zip(node.global_weights, done.result.weights, strict=True):
            np.testing.assert_array_equal(got, want)


def test_thirty_percent_loss_duplication_reordering_correct_aggregates() -> None:
    net = make_net(5, loss=0.3, dup=0.2, jitter_s=0.05, seed=3, round_deadline_s=8.0)
    net.run(4.0)
    leader = min(i for i, n in net.nodes.items() if n.is_leader)
    assert all(n.leader == leader for n in net.nodes.values())
    for k in range(3):
        net.start_round(leader)

        def done_k(n: Net, k: int = k) -> bool:
            return len(_completed(n)) > k

        net.run(net.now_s + 12.0, stop=done_k)
        assert len(_completed(net)) == k + 1
        net.run(net.now_s + 1.0)
    for done in _completed(net):
        assert len(done.result.participants) >= 3  # the quorum
        _assert_correct(net, done)
    stats = [n.wire.stats for n in net.nodes.values()]
    assert sum(s.replayed for s in stats) > 0  # duplicated datagrams were refused
    assert net.dropped > 0
    # lost chunks were asked for (NACK) and re-sent selectively
    assert sum(n.stats.nacks_sent for n in net.nodes.values()) > 0
    assert sum(n.stats.chunks_resent for n in net.nodes.values()) > 0


def test_follower_killed_mid_round_does_not_stall() -> None:
    net = make_net(5, round_deadline_s=5.0)
    _elect(net)
    net.no_train.add(4)  # it receives the model, then dies before answering
    start = net.now_s
    net.start_round(1)
    net.run(start + 0.1)
    net.down.add(4)
    net.run(start + 10.0, stop=lambda n: bool(_completed(n)))
    (done,) = _completed(net)
    assert done.result.participants == (1, 2, 3, 5)
    assert done.result.stragglers == (4,)
    assert done.result.finished_s <= start + 5.0 + 0.5
    _assert_correct(net, done)


def test_no_quorum_fails_and_keeps_the_model() -> None:
    net = make_net(5, round_deadline_s=3.0)
    _elect(net)
    before = [w.copy() for w in net.nodes[1].global_weights]
    net.no_train.update({2, 3, 4, 5})
    net.start_round(1)
    net.run(net.now_s + 5.0)
    failed = [e for e in net.of_type(RoundFailed) if isinstance(e, RoundFailed)]
    assert len(failed) == 1 and failed[0].arrived == (1,)
    assert failed[0].stragglers == (2, 3, 4, 5)
    assert net.nodes[1].model_round == 0
    for a, b in zip(net.nodes[1].global_weights, before, strict=True):
        np.testing.assert_array_equal(a, b)


def test_leader_silent_lowest_live_id_takes_over_and_swarm_continues() -> None:
    net = make_net(5)
    _elect(net)
    net.start_round(1)
    net.run(net.now_s + 3.0, stop=lambda n: bool(_completed(n)))
    assert len(_completed(net)) == 1
    net.down.add(1)
    killed_at = net.now_s
    net.run(killed_at + 5.0)
    live = [n for i, n in net.nodes.items() if i != 1]
    assert all(n.leader == 2 for n in live)
    changes = [e for e in net.of_type(LeaderChanged, 3) if isinstance(e, LeaderChanged)]
    assert changes[-1].old_leader == 1 and changes[-1].new_leader == 2
    assert net.nodes[2].is_leader
    r = net.start_round(2)
    assert r == 2  # numbering continues
    net.run(net.now_s + 12.0, stop=lambda n: len(_completed(n)) == 2)
    done = _completed(net)[-1]
    assert done.result.participants == (2, 3, 4, 5)
    _assert_correct(net, done)
    # the old leader restarts with a fresh counter: it joins and follows node 2
    net.nodes[1] = RoundNode(make_config(1, 5, counter_start=10**9), initial_weights())
    net.down.discard(1)
    net.run(net.now_s + 4.0)
    assert net.nodes[1].leader == 2 and all(n.leader == 2 for n in net.nodes.values())
    assert net.nodes[1].model_round == 2  # result re-sent after its heartbeat showed round 0


def test_follower_that_missed_a_round_keeps_last_global_model() -> None:
    net = make_net(5)
    _elect(net)
    net.start_round(1)
    net.run(net.now_s + 3.0, stop=lambda n: bool(_completed(n)))
    first = _completed(net)[0].result
    net.run(net.now_s + 1.0)
    assert net.nodes[5].model_round == 1
    net.down.add(5)
    net.start_round(1)
    net.run(net.now_s + 12.0, stop=lambda n: len(_completed(n)) == 2)
    assert 5 in _completed(net)[-1].result.stragglers or 5 not in (
        _completed(net)[-1].result.participants
    )
    assert net.nodes[5].model_round == 1
    for a, b in zip(net.nodes[5].global_weights, first.weights, strict=True):
        np.testing.assert_array_equal(a, b)
    net.down.discard(5)
    net.run(net.now_s + 3.0)
    assert net.nodes[5].model_round == 2  # caught up from the leader's bounded re-send


def test_forged_and_replayed_peer_datagrams_are_counted_not_obeyed() -> None:
    net = make_net(3)
    _elect(net)
    evil = WireCodec(42, 1, b"not-the-swarm-key-but-long-enough", counter_start=5)
    for d in evil.encode(MsgType.MODEL, 99, b"\x00" * 2000):
        net.inject(2, d)
    replay = [d for dest, d in net.log if dest == 2][-1]  # a genuine datagram, sent again
    net.inject(2, replay)
    net.inject(2, replay)
    net.inject(2, b"\x00" * 10)
    net.inject(2, b"\x01" * 1500)
    net.run(net.now_s + 1.0)
    st = net.nodes[2].wire.stats
    assert st.forged == 2 and st.replayed == 2 and st.truncated >= 1 and st.oversized == 1
    assert not net.of_type(RoundFailed) and net.nodes[2].leader == 1


def test_usage_errors_and_app_broadcast() -> None:
    net = make_net(3)
    _elect(net)
    with pytest.raises(NotLeaderError):
        net.nodes[2].start_round(net.now_s)
    with pytest.raises(NoTrainingRequestError):
        net.nodes[2].submit_update(initial_weights(), 1, net.now_s)
    net.no_train.add(1)
    net.start_round(1)
    with pytest.raises(RoundInProgressError):
        net.nodes[1].start_round(net.now_s)
    net.nodes[1].broadcast_app(b"plan" * 500, net.now_s, tag=7)
    net.run(net.now_s + 0.5)
    apps = [e for e in net.of_type(AppMessage) if isinstance(e, AppMessage)]
    assert {(a.sender, a.tag, a.payload) for a in apps} == {(1, 7, b"plan" * 500)}
    assert len(apps) == 2
    assert not net.of_type(GlobalModelUpdated, 2)


def test_partition_heals_lower_id_leader_wins() -> None:
    net = make_net(4)
    _elect(net)
    # node 1 is cut off: the others elect node 2
    net.down.add(1)
    net.run(net.now_s + 5.0)
    assert all(net.nodes[i].leader == 2 for i in (2, 3, 4))
    assert net.nodes[1].leader == 1  # it never noticed (its own view)
    net.down.discard(1)  # the partition heals: two claimants, the lower id wins
    net.run(net.now_s + 2.0)
    assert all(n.leader == 1 for n in net.nodes.values())
    stepped = [e for e in net.of_type(LeaderChanged, 2) if isinstance(e, LeaderChanged)]
    assert stepped[-1].new_leader == 1 and not stepped[-1].is_self


def test_submit_for_a_superseded_round_is_ignored() -> None:
    net = make_net(3)
    _elect(net)
    net.no_train.update({1, 2, 3})
    net.start_round(1)
    net.run(net.now_s + 0.5)
    node2 = net.nodes[2]
    assert node2.submit_update(initial_weights(), 5, net.now_s, round_no=0) is False
    assert node2.submit_update(initial_weights(), 5, net.now_s, round_no=1) is True


@settings(max_examples=12, deadline=None)
@given(
    st.integers(0, 10_000),
    st.floats(0.0, 0.4),
    st.floats(0.0, 0.3),
)
def test_property_rounds_complete_with_the_fedavg_of_what_arrived(
    seed: int, loss: float, dup: float
) -> None:
    net = make_net(4, loss=loss, dup=dup, jitter_s=0.03, seed=seed)
    net.run(4.0)
    # with loss a claim can be lost for a moment (seed 2069, loss 0.249: {1, 2} at 4.0 s, {1}
    # 2 ms later): wait, in simulated time, until every node follows the same leader
    net.run(12.0, stop=lambda n: len({x.leader for x in n.nodes.values()}) == 1)
    leaders = {n.leader for n in net.nodes.values()}
    assert len(leaders) == 1
    (leader,) = leaders
    assert leader is not None
    net.start_round(leader)
    net.run(net.now_s + 15.0, stop=lambda n: bool(_completed(n)) or bool(n.of_type(RoundFailed)))
    (done,) = _completed(net)
    assert len(done.result.participants) >= 2  # the quorum of 4
    _assert_correct(net, done)


def test_single_drone_swarm_rounds_alone() -> None:
    net = make_net(1)
    net.run(3.0)
    assert net.nodes[1].is_leader
    net.start_round(1)
    net.run(net.now_s + 1.0, stop=lambda n: bool(_completed(n)))
    (done,) = _completed(net)
    assert done.result.participants == (1,)
    _assert_correct(net, done)
