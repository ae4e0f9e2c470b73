"""Leg completion and lost drones (pure): every drone not lost must have landed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from companion.app.completion import (
    PeerLost,
    PeerRejoined,
    PeerWatch,
    delivery_outcome,
    leg_progress,
)
from companion.app.protocol import Plan, PlannedLeg, Status, decode_plan, encode_plan
from companion.config import ConfigError, loads_config
from tests.companion._app_harness import swarm_toml

LEG = PlannedLeg(0, (0, 5), ((10.0, 20.0),), 0.0, "maintain", "r", 100.0)
PLAN = Plan(1, (LEG,), 0, 0.0, (100.0, 100.0, 100.0), (0,), (), 0.0)


def _st(d: int, legs_done: int, ready: bool = True) -> Status:
    return Status(d, legs_done, "landed", 90.0, ready, 10.0)


def test_a_silent_airborne_drone_blocks_the_leg() -> None:
    sts = {1: _st(1, 1), 2: _st(2, 1), 3: _st(3, 0, ready=False)}
    p = leg_progress(PLAN, sts, fresh=[1, 2], lost=[], drone_ids=(1, 2, 3), at_destination=True)
    assert not p.landed and not p.ready and p.waiting_for == (3,)


def test_a_lost_drone_no_longer_blocks() -> None:
    sts = {1: _st(1, 1), 2: _st(2, 1), 3: _st(3, 0)}
    p = leg_progress(PLAN, sts, fresh=[1, 2], lost=[3], drone_ids=(1, 2, 3), at_destination=False)
    assert p.landed and p.ready and p.waiting_for == ()


def test_a_stale_landed_drone_blocks_departure_but_not_the_destination() -> None:
    sts = {1: _st(1, 1), 2: _st(2, 1)}
    mid = leg_progress(PLAN, sts, fresh=[1], lost=[], drone_ids=(1, 2), at_destination=False)
    assert mid.landed and not mid.ready and mid.waiting_for == (2,)
    end = leg_progress(PLAN, sts, fresh=[1], lost=[], drone_ids=(1, 2), at_destination=True)
    assert end.landed and end.ready


def test_a_drone_never_heard_of_blocks() -> None:
    p = leg_progress(PLAN, {1: _st(1, 1)}, fresh=[1], lost=[], drone_ids=(1, 2),
                     at_destination=True)  # fmt: skip
    assert not p.landed and p.waiting_for == (2,)


def test_peer_watch_loses_after_the_timeout_counted_from_the_last_status() -> None:
    w = PeerWatch((1, 2, 3), 1, lost_after_s=30.0, stale_after_s=4.0)
    assert w.update({1: 0.0, 2: 0.0, 3: 0.0}, 0.0) == []
    assert w.update({1: 29.0, 2: 29.0, 3: 0.0}, 29.0) == []  # silent 29 s: waited for
    assert w.update({1: 31.0, 2: 31.0, 3: 0.0}, 31.0) == [PeerLost(3, 31.0)]
    assert w.update({1: 40.0, 2: 40.0, 3: 0.0}, 40.0) == []  # said once
    assert w.update({1: 50.0, 2: 50.0, 3: 49.0}, 50.0) == [PeerRejoined(3, 50.0)]
    assert [e["event"] for e in w.log] == ["lost", "rejoined"]


def test_peer_watch_counts_a_never_heard_drone_from_its_start_and_spares_settled_ones() -> None:
    w = PeerWatch((1, 2, 3), 1, lost_after_s=30.0, stale_after_s=4.0)
    w.update({1: 100.0}, 100.0)
    assert w.update({1: 131.0}, 131.0, settled=[3]) == [PeerLost(2, 31.0)]
    assert w.lost == {2}


def test_peer_watch_rejects_a_timeout_below_staleness() -> None:
    with pytest.raises(ValueError, match="must exceed"):
        PeerWatch((1, 2), 1, lost_after_s=3.0, stale_after_s=4.0)


def test_plan_carries_the_lost_drones_and_the_outcome() -> None:
    p = replace(PLAN, done=True, lost=(3,))
    back = decode_plan(encode_plan(p))
    assert back.lost == (3,)
    assert delivery_outcome(back) == "partial"
    assert delivery_outcome(replace(back, lost=())) == "complete"
    assert delivery_outcome(PLAN) == ""
    old = encode_plan(PLAN).replace(b',"lost":[]', b"")  # an older companion's plan
    assert decode_plan(old).lost == ()


@pytest.mark.parametrize(
    ("value", "problem"),
    [("5", "must be in [10, 86400], got 5"), ('"x"', "must be a number, got 'x'")],
)
def test_peer_lost_s_is_validated_with_one_line(value: str, problem: str, tmp_path: Path) -> None:
    text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path, predictor="model")
    with pytest.raises(ConfigError) as info:
        loads_config(text.replace("[request]", f"peer_lost_s = {value}\n[request]"), "s.toml")
    assert str(info.value) == f"s.toml: swarm.peer_lost_s: {problem}"
    ok = loads_config(text, "s.toml")
    assert ok.peer_lost_s == 180.0
