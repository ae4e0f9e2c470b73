"""The leader's re-composition after a vehicle change (companion.app.recompose, MissionLeader)."""

from __future__ import annotations

from dataclasses import replace

from companion.app.mission import MissionLeader
from companion.app.protocol import (
    Plan,
    Status,
    decode_plan,
    decode_status,
    encode_plan,
    encode_status,
)
from companion.app.recompose import SETTLE_S, change_counts, recompose_due
from companion.core.compose import make_composer
from companion.core.compose.base import leg_travel_s
from companion.core.energy import PAPER_PROFILE
from companion.core.model import DeliveryWindow, Request
from companion.core.skyway import default_network

NET = default_network()
REQ = Request(1, 0, 63, (0.3, 0.5, 0.4), DeliveryWindow(600.0, 900.0))
IDS = (1, 2, 3)


def _leader() -> MissionLeader:
    return MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                         REQ, IDS)  # fmt: skip


def _plan() -> Plan:
    ld = _leader()
    p = ld.next_plan(ld.initial_plan(1), 1, {}, 50.0)
    return replace(p, extra={"changes": {"1": 0, "2": 0, "3": 0}})


def _st(d: int, *, changes: int = 1, node: int | None = 0, phase: str = "landed",
        ready: bool = True, legs_done: int = 0) -> Status:  # fmt: skip
    return Status(d, legs_done, phase, 100.0, ready, 300.0, at_node=node, changes=changes)


def test_status_and_plan_carry_the_new_fields() -> None:
    s = _st(2, node=18)
    assert decode_status(encode_status(s)) == s
    p = _plan()
    assert decode_plan(encode_plan(p)) == p


def test_no_change_nothing_to_do_and_unaccounted_changes_wait_for_a_ready_swarm() -> None:
    p = _plan()
    st = {d: _st(d, changes=0) for d in IDS}
    assert recompose_due(p, st, IDS, IDS).action == "none"
    st = {1: _st(1), 2: _st(2, ready=False), 3: _st(3, changes=0)}
    r = recompose_due(p, st, IDS, IDS)
    assert r.action == "wait" and r.changed == (1, 2) and not r.split
    assert recompose_due(p, {**st, 2: _st(2)}, [1, 3], IDS).action == "wait"  # 2 not fresh


def test_every_drone_ready_at_one_node_is_composed_from_there() -> None:
    st = {d: _st(d) for d in IDS}
    r = recompose_due(_plan(), st, IDS, IDS)
    assert r.action == "compose" and r.node_id == 0 and r.battery_pct == (100.0,) * 3
    recorded = replace(_plan(), extra={"changes": change_counts(st)})
    assert recompose_due(recorded, st, IDS, IDS).action == "none"  # accounted for


def test_a_split_swarm_waits_then_flies_the_interrupted_legs_again() -> None:
    st = {1: _st(1, changes=0, node=None, phase="cruise"), 2: _st(2), 3: _st(3, changes=0)}
    r = recompose_due(_plan(), st, IDS, IDS)
    assert r.action == "wait" and r.split
    r = recompose_due(_plan(), st, IDS, IDS, mixed_for_s=SETTLE_S)
    assert r.action == "refly" and r.changed == (2,)
    st = {1: _st(1, changes=0, node=18), 2: _st(2, node=0), 3: _st(3, changes=0, node=18)}
    assert recompose_due(_plan(), st, IDS, IDS, mixed_for_s=SETTLE_S).action == "refly"


def test_recompose_starts_from_the_actual_node_battery_and_time() -> None:
    ld = _leader()
    p = _plan()  # leg 1 0-18 composed at vehicle 50 s (T0)
    st = {d: _st(d) for d in IDS}
    nxt = ld.recompose(p, 1, st, 0, (100.0, 100.0, 100.0), 50.0 + 170.0)
    assert len(nxt.legs) == 2 and nxt.legs[1].index == 1
    assert nxt.state_node == 0 and nxt.state_time_s == 170.0
    assert nxt.legs[1].path[0] == 0
    # going on from there reaches the destination with its take-off held to the window
    last = nxt
    while not last.done and last.legs[-1].path[-1] != REQ.destination_node:
        k = len(last.legs)
        done = {d: _st(d, changes=1, legs_done=k) for d in IDS}
        last = ld.next_plan(last, 1, done, 0.0)
    leg = last.legs[-1]
    assert leg.path[-1] == REQ.destination_node and leg.takeoff_s is not None
    assert leg.expected_arrival_s >= REQ.window.start_s
    assert abs(leg.takeoff_s + leg_travel_s(leg.speed_phases) - leg.expected_arrival_s) < 1e-6
