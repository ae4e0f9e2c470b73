"""The leader's side of issue 17 item 3: the flown speed in the status, the re-plan within it."""

from __future__ import annotations

import json

import pytest

from companion.app.mission import MissionLeader
from companion.app.plan_hold import replan_within
from companion.app.protocol import ProtocolError, Status, decode_status, encode_status
from companion.core.compose import make_composer
from companion.core.energy import PAPER_PROFILE
from companion.core.model import DeliveryWindow, Request
from companion.core.skyway import default_network

NET = default_network()
REQ = Request(1, 0, 85, (0.3, 0.4), DeliveryWindow(300.0, 3000.0))


def _status(d: int, flown: float | None) -> Status:
    return Status(d, 1, "landed", 100.0, True, 500.0, flown_m_s=flown)


def test_the_flown_speed_travels_in_the_status_backward_compatibly() -> None:
    s = _status(2, 14.9)
    assert decode_status(encode_status(s)) == s
    d = json.loads(encode_status(s))
    del d["flown_m_s"]  # an older companion's status
    assert decode_status(json.dumps(d).encode()).flown_m_s is None
    for bad in (-1.0, 0.0, "fast", [1]):
        d["flown_m_s"] = bad
        with pytest.raises(ProtocolError):
            decode_status(json.dumps(d).encode())


def test_the_leader_replans_within_the_slowest_speed_flown() -> None:
    leader = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                           REQ, (1, 2))  # fmt: skip
    plan = leader.next_plan(leader.initial_plan(1), 1, {}, 50.0)
    assert plan.legs[0].phases[0][1] > 25.0
    held = {1: _status(1, None), 2: _status(2, None)}
    assert replan_within(leader, held, "heuristic", NET, PAPER_PROFILE) is None
    slow = {1: _status(1, 18.0), 2: _status(2, 15.0)}
    line = replan_within(leader, slow, "heuristic", NET, PAPER_PROFILE)
    assert line is not None and line.startswith("drone 2 flies at most 15.0 m/s")
    assert leader.speed_cap_m_s == 15.0
    assert replan_within(leader, slow, "heuristic", NET, PAPER_PROFILE) is None  # no tighter
    nxt = leader.next_plan(plan, 1, slow, 200.0)
    assert all(v <= 15.0 for _, v in nxt.legs[-1].phases)
    # the leg flown is re-timed at the speed flown: the next state is later than planned
    fast = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                         REQ, (1, 2))  # fmt: skip
    assert nxt.state_time_s > fast.advance(plan, {}).state_time_s
