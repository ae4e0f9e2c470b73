"""Charging time and pad batches."""

from __future__ import annotations

import pytest

from companion.core.charging import ChargingError, node_time_s, recharge_times_s, schedule_charging
from companion.core.energy import PAPER_PROFILE


def test_enough_pads_no_wait() -> None:
    s = schedule_charging([10.0, 20.0, 30.0], pads=3)
    assert s.wait_s == (0.0, 0.0, 0.0)
    assert s.makespan_s == 30.0
    assert s.swarm_wait_s == 0.0


def test_batches_when_pads_are_short() -> None:
    s = schedule_charging([100.0] * 5, pads=2)
    assert s.makespan_s == 300.0
    assert s.wait_s == (0.0, 0.0, 100.0, 100.0, 200.0)
    assert s.swarm_wait_s == 200.0


def test_busy_pads() -> None:
    s = schedule_charging([10.0], pads=2, pad_free_at_s=[50.0, 5.0])
    assert s.start_s == (5.0,)


def test_no_pads_is_an_error() -> None:
    with pytest.raises(ChargingError):
        schedule_charging([1.0], pads=0)


def test_node_time_counts_overhead_and_batches() -> None:
    ct = recharge_times_s(PAPER_PROFILE, [50.0, 50.0])
    assert ct[0] == pytest.approx(0.5 * PAPER_PROFILE.battery_capacity_j / 450.0)
    one_pad = node_time_s(PAPER_PROFILE, [50.0, 50.0], pads=1, overhead_s=30.0)
    two_pads = node_time_s(PAPER_PROFILE, [50.0, 50.0], pads=2, overhead_s=30.0)
    assert one_pad == pytest.approx(30.0 + 2 * ct[0])
    assert two_pads == pytest.approx(30.0 + ct[0])
