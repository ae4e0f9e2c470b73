"""The pad reservation table and swarm charging bookings in it."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.charging import schedule_charging
from companion.core.fleet.pads import book_charging, probe_charging
from companion.core.fleet.reservations import Reservation, ReservationError, ReservationTable


def test_overlapping_reservations_fill_the_pads_then_refuse() -> None:
    t = ReservationTable({1: 2})
    t.reserve(Reservation(1, 0.0, 100.0, owner=1))
    t.reserve(Reservation(1, 50.0, 150.0, owner=2))
    assert t.occupancy(1, 75.0) == 2 and t.occupancy(1, 120.0) == 1
    with pytest.raises(ReservationError, match="exceed its 2 pads"):
        t.reserve(Reservation(1, 90.0, 95.0, owner=3))
    t.reserve(Reservation(1, 100.0, 140.0, owner=3))  # half-open: starts as the first ends


def test_earliest_free_waits_for_an_end_and_uses_gaps_between_reservations() -> None:
    t = ReservationTable({4: 1})
    t.reserve(Reservation(4, 100.0, 200.0, owner=1))
    t.reserve(Reservation(4, 260.0, 300.0, owner=2))
    assert t.earliest_free(4, 0.0, 100.0) == 0.0  # fits before the first
    assert t.earliest_free(4, 50.0, 100.0) == 300.0  # neither before it nor in the 60 s gap
    assert t.earliest_free(4, 150.0, 60.0) == 200.0  # the gap
    assert t.earliest_free(4, 150.0, 0.0) == 150.0


def test_pads_count_multi_pad_reservations_and_capacity() -> None:
    t = ReservationTable({2: 3})
    t.reserve(Reservation(2, 0.0, 10.0, owner=1, pads=2))
    assert t.earliest_free(2, 0.0, 5.0, pads=1) == 0.0
    assert t.earliest_free(2, 0.0, 5.0, pads=2) == 10.0
    with pytest.raises(ReservationError, match="3 pads, 4 asked"):
        t.earliest_free(2, 0.0, 5.0, pads=4)
    assert t.busy_pad_s(2, 0.0, 5.0) == 10.0


def test_release_frees_the_pad_and_unknown_ones_are_refused() -> None:
    t = ReservationTable({1: 1})
    r = t.reserve(Reservation(1, 0.0, 50.0, owner=1))
    assert t.earliest_free(1, 0.0, 10.0) == 50.0
    t.release(r)
    assert t.earliest_free(1, 0.0, 10.0) == 0.0 and t.reservations(1) == ()
    with pytest.raises(ReservationError, match="no such reservation"):
        t.release(r)
    assert t.release_all([r]) == 0


def test_bad_input_gives_clear_errors() -> None:
    with pytest.raises(ReservationError, match="at least one pad"):
        ReservationTable({1: 0})
    t = ReservationTable({1: 1})
    with pytest.raises(ReservationError, match="unknown node 9"):
        t.earliest_free(9, 0.0, 1.0)
    with pytest.raises(ReservationError, match="ends before it starts"):
        Reservation(1, 5.0, 1.0, owner=1)
    with pytest.raises(ReservationError, match="finite"):
        Reservation(1, 0.0, float("inf"), owner=1)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.0, 500.0), min_size=1, max_size=5),
    st.integers(1, 5),
)
def test_booking_on_an_empty_table_is_the_single_swarm_schedule(
    charges: list[float], pads: int
) -> None:
    t = ReservationTable({0: pads})
    b = book_charging(t, 0, 1000.0, charges, owner=1)
    alone = schedule_charging(charges, pads)
    assert b.makespan_s == pytest.approx(alone.makespan_s)
    assert b.pad_wait_s == pytest.approx(alone.swarm_wait_s, abs=1e-6)


def test_a_second_swarm_waits_for_the_first_and_a_probe_books_nothing() -> None:
    t = ReservationTable({0: 2})
    book_charging(t, 0, 0.0, (300.0, 200.0), owner=1)
    probe = probe_charging(t, 0, 100.0, (100.0,), owner=2)
    assert probe.start_s == (200.0,) and probe.makespan_s == 200.0
    assert len(t.reservations(0)) == 2
    booked = book_charging(t, 0, 100.0, (100.0,), owner=2)
    assert booked.start_s == probe.start_s and len(t.reservations(0)) == 3
