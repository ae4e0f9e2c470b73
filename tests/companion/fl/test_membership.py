"""Membership: join wait, election of the lowest live id, silent leaders, claims."""

from __future__ import annotations

from companion.fl.membership import Membership


def _m(node: int = 3) -> Membership:
    return Membership(node, (1, 2, 3, 4), leader_timeout_s=3.0, peer_timeout_s=3.0, join_wait_s=2.0)


def test_join_wait_then_the_lowest_live_id_leads() -> None:
    m = _m()
    m.start(0.0)
    m.heard(4, 0.1)
    m.heard(2, 0.2)
    assert m.check(1.9) is None and m.leader is None
    assert m.next_timer_s() == 2.0
    ev = m.check(2.0)
    assert ev is not None and ev.new_leader == 2 and not ev.is_self and ev.reason == "election"


def test_a_silent_leader_is_replaced_without_it() -> None:
    m = _m()
    m.start(0.0)
    m.on_claim(1, 0.5)
    m.heard(1, 0.5)
    m.heard(2, 3.0)
    assert m.next_timer_s() == 3.5
    ev = m.check(3.5)
    assert ev is not None and (ev.old_leader, ev.new_leader) == (1, 2)
    assert ev.reason == "leader 1 silent"


def test_claims_lower_id_wins_higher_only_when_the_leader_is_dead() -> None:
    m = _m()
    m.start(0.0)
    m.heard(2, 0.0)
    assert m.on_claim(2, 0.0) is not None  # joined
    m.heard(4, 0.1)
    assert m.on_claim(4, 0.1) is None  # higher id, leader 2 live
    m.heard(4, 5.0)
    ev = m.on_claim(4, 5.0)  # leader 2 not heard for 5 s: not live
    assert ev is not None and ev.new_leader == 4
    m.heard(1, 5.1)
    ev = m.on_claim(1, 5.1)
    assert ev is not None and ev.new_leader == 1 and ev.reason == "1 claims the lead"
    assert m.live_nodes(5.1) == {1, 3, 4}
