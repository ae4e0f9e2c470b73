"""A swarm's charging at a node whose pads other swarms share, booked in a reservation table.

Each drone, in the swarm's order, takes the earliest interval in which one pad stays free for its
whole charge (:meth:`ReservationTable.earliest_free`). On an empty table this is exactly the
single-swarm first-come-first-served batching of :func:`companion.core.charging.schedule_charging`
(each drone takes the earliest-free pad), so one swarm alone sees the paper's node times.

Examples
--------
>>> t = ReservationTable({3: 2})
>>> b = book_charging(t, 3, 100.0, (60.0, 30.0, 40.0), owner=1)
>>> b.start_s, b.makespan_s, b.pad_wait_s
((100.0, 100.0, 130.0), 70.0, 10.0)
>>> probe_charging(t, 3, 100.0, (60.0,), owner=2).start_s  # waits for a pad, nothing booked
(160.0,)
>>> len(t.reservations(3))
3
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.charging import recharge_times_s
from companion.core.compose.base import NodeTime
from companion.core.energy import DroneProfile
from companion.core.fleet.reservations import Reservation, ReservationTable


@dataclass(frozen=True)
class ChargeBooking:
    """One swarm's charging at a node, in day time (seconds since the day's start)."""

    node_id: int
    arrival_s: float
    start_s: tuple[float, ...]
    end_s: tuple[float, ...]
    reservations: tuple[Reservation, ...]

    @property
    def makespan_s(self) -> float:
        """From landing until the last drone is charged (the node time)."""
        return max(self.end_s, default=self.arrival_s) - self.arrival_s

    @property
    def longest_charge_s(self) -> float:
        """The longest single drone's charge."""
        return max((e - s for s, e in zip(self.start_s, self.end_s, strict=True)), default=0.0)

    @property
    def pad_wait_s(self) -> float:
        """Node time beyond the longest charge: waiting for pads (own batches and other swarms)."""
        return self.makespan_s - self.longest_charge_s

    def node_time(self) -> NodeTime:
        """The composers' view of it."""
        return NodeTime(self.makespan_s, self.pad_wait_s, self.makespan_s)


def book_charging(
    table: ReservationTable,
    node_id: int,
    arrival_s: float,
    charge_times_s: Sequence[float],
    owner: int,
) -> ChargeBooking:
    """Reserve a pad for each drone (in order) from ``arrival_s``; drones needing no charge
    hold no pad."""
    starts: list[float] = []
    ends: list[float] = []
    held: list[Reservation] = []
    for c in charge_times_s:
        if c <= 0.0:
            starts.append(arrival_s)
            ends.append(arrival_s)
            continue
        s = table.earliest_free(node_id, arrival_s, c)
        held.append(table.reserve(Reservation(node_id, s, s + c, owner)))
        starts.append(s)
        ends.append(s + c)
    return ChargeBooking(node_id, arrival_s, tuple(starts), tuple(ends), tuple(held))


def probe_charging(
    table: ReservationTable,
    node_id: int,
    arrival_s: float,
    charge_times_s: Sequence[float],
    owner: int,
) -> ChargeBooking:
    """What :func:`book_charging` would give, leaving the table as it was."""
    booking = book_charging(table, node_id, arrival_s, charge_times_s, owner)
    table.release_all(booking.reservations)
    return booking


class FleetPads:
    """The :class:`~companion.core.compose.base.PadSchedule` a fleet swarm's composer sees: node
    times against the shared table, for a mission that started at day time ``offset_s``."""

    def __init__(
        self, table: ReservationTable, profile: DroneProfile, offset_s: float, owner: int
    ) -> None:
        self.table = table
        self.profile = profile
        self.offset_s = offset_s
        self.owner = owner

    def charge_times_s(self, battery_pct: Sequence[float]) -> list[float]:
        """Full recharge time of each drone (as the single-swarm node time)."""
        return recharge_times_s(self.profile, [max(0.0, b) for b in battery_pct])

    def node_time(self, node_id: int, arrival_s: float, battery_pct: Sequence[float]) -> NodeTime:
        """Node time landing at mission time ``arrival_s``, waiting for other swarms included."""
        day_s = self.offset_s + arrival_s
        times = self.charge_times_s(battery_pct)
        return probe_charging(self.table, node_id, day_s, times, self.owner).node_time()
