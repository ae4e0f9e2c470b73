"""Sequence accounting and heartbeat liveness of LinkHealth."""

from __future__ import annotations

import pytest

from companion.link.health import LinkEstablished, LinkHealth, LinkLost, LinkRecovered


def _feed(h: LinkHealth, seqs: list[int]) -> None:
    for i, s in enumerate(seqs):
        h.on_message(1, 1, s, False, i * 0.01)


def test_wraparound_is_not_loss() -> None:
    h = LinkHealth(1)
    _feed(h, [250, 251, 252, 253, 254, 255, 0, 1, 2])
    st = h.streams[(1, 1)]
    assert st.lost == 0 and st.received == 9


def test_gap_counts_loss_and_late_frame_is_forgiven() -> None:
    h = LinkHealth(1)
    _feed(h, [10, 11, 15])  # 12, 13, 14 lost
    assert h.streams[(1, 1)].lost == 3
    _feed(h, [13])  # 13 was only late
    st = h.streams[(1, 1)]
    assert st.lost == 2 and st.reordered == 1
    _feed(h, [15])  # a duplicate of the newest frame: not loss, not new
    assert st.lost == 2 and st.reordered == 2
    assert h.snapshot(1.0).loss_pct == pytest.approx(100 * 2 / (st.received + 2))


def test_streams_are_separate_and_own_frames_ignored() -> None:
    h = LinkHealth(1, own_ids=(1, 191))
    h.on_message(1, 1, 5, False, 0.0)
    h.on_message(1, 1, 6, False, 0.0)
    h.on_message(1, 100, 200, False, 0.0)  # another component: its own sequence
    h.on_message(1, 191, 0, False, 0.0)  # our echo
    assert set(h.streams) == {(1, 1), (1, 100)}
    assert h.snapshot(0.0).lost == 0


def test_heartbeat_lifecycle_and_adoption() -> None:
    h = LinkHealth(0, lost_after_s=3.0)
    assert h.on_message(9, 1, 0, True, 0.0, from_autopilot=False) == []  # a GCS: not adopted
    ev = h.on_message(4, 1, 0, True, 1.0)
    assert ev == [LinkEstablished(4, 1.0)] and h.vehicle_sysid == 4
    assert h.deadline_s() == 4.0
    assert h.check(3.9) == []
    assert h.check(4.0) == [LinkLost(4, 1.0, 4.0)]
    assert h.check(5.0) == []  # reported once
    (rec,) = h.on_message(4, 1, 1, True, 9.0)
    assert isinstance(rec, LinkRecovered) and rec.gap.duration_s == 8.0
    with pytest.raises(ValueError):
        LinkHealth(1, lost_after_s=0)
