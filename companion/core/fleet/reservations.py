"""Pad reservations in time: per node, intervals of pad occupancy against its pad count.

A node has ``pads`` charging pads. A :class:`Reservation` holds ``pads`` of them (usually one: one
drone charging) over ``[start_s, end_s)`` for an ``owner`` (a swarm). The table only counts pads
over time; it does not name them. That is enough: a set of intervals whose overlap never exceeds
the pad count can always be given concrete pads (interval graphs are perfect, so their chromatic
number equals their largest clique — Golumbic, *Algorithmic Graph Theory and Perfect Graphs*,
1980, ch. 8), so counting is exact for whole intervals.

The table is pure: times are passed in, nothing reads a clock; bad input raises
:class:`ReservationError`.

Examples
--------
>>> t = ReservationTable({7: 2})
>>> a = t.reserve(Reservation(7, 0.0, 100.0, owner=1))
>>> b = t.reserve(Reservation(7, 50.0, 150.0, owner=2))
>>> t.occupancy(7, 60.0), t.earliest_free(7, 20.0, 40.0)
(2, 100.0)
>>> t.release(a)
>>> t.earliest_free(7, 20.0, 40.0)
20.0
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


class ReservationError(ValueError):
    """An impossible reservation: unknown node, more pads than the node has, overbooking."""


@dataclass(frozen=True, order=True)
class Reservation:
    """``pads`` pads of node ``node_id`` held by ``owner`` over ``[start_s, end_s)``."""

    node_id: int
    start_s: float
    end_s: float
    owner: int
    pads: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and math.isfinite(self.end_s)):
            raise ReservationError(f"reservation times must be finite: {self}")
        if self.end_s < self.start_s:
            raise ReservationError(f"reservation ends before it starts: {self}")
        if self.pads < 1:
            raise ReservationError(f"a reservation holds at least one pad, got {self.pads}")

    @property
    def duration_s(self) -> float:
        """Length of the interval."""
        return self.end_s - self.start_s


class ReservationTable:
    """Per-node pad occupancy over time (see the module docstring).

    Reservations are kept per node sorted by start; queries look only at those that can overlap
    the asked interval, so a day's table stays fast while few are live at any moment.
    """

    def __init__(self, pads_by_node: Mapping[int, int]) -> None:
        for node, pads in pads_by_node.items():
            if pads < 1:
                raise ReservationError(f"node {node} needs at least one pad, got {pads}")
        self._pads = dict(pads_by_node)
        self._by_node: dict[int, list[Reservation]] = {n: [] for n in self._pads}
        self._longest_s: dict[int, float] = dict.fromkeys(self._pads, 0.0)

    def capacity(self, node_id: int) -> int:
        """Pads at ``node_id``."""
        try:
            return self._pads[node_id]
        except KeyError:
            raise ReservationError(f"unknown node {node_id}") from None

    def reservations(self, node_id: int) -> tuple[Reservation, ...]:
        """Every reservation at ``node_id``, by start time."""
        self.capacity(node_id)
        return tuple(self._by_node[node_id])

    def nodes(self) -> tuple[int, ...]:
        """The nodes, sorted."""
        return tuple(sorted(self._pads))

    def _overlapping(self, node_id: int, start_s: float, end_s: float) -> list[Reservation]:
        """Reservations at the node whose interval meets ``[start_s, end_s)``."""
        rows = self._by_node[node_id]
        lo = bisect.bisect_left(rows, start_s - self._longest_s[node_id], key=_start)
        hi = bisect.bisect_left(rows, end_s, key=_start)
        return [r for r in rows[lo:hi] if r.end_s > start_s and r.duration_s > 0.0]

    def occupancy(self, node_id: int, t_s: float) -> int:
        """Pads held at instant ``t_s``."""
        self.capacity(node_id)
        return sum(r.pads for r in self._overlapping(node_id, t_s, t_s + 1e-9) if r.start_s <= t_s)

    def peak(self, node_id: int, start_s: float, end_s: float) -> int:
        """Most pads held at any instant of ``[start_s, end_s)``."""
        self.capacity(node_id)
        live = self._overlapping(node_id, start_s, max(end_s, start_s + 1e-9))
        points = [start_s, *(r.start_s for r in live if r.start_s > start_s)]
        return max(
            (sum(r.pads for r in live if r.start_s <= p < r.end_s) for p in points), default=0
        )

    def earliest_free(self, node_id: int, t_s: float, duration_s: float, pads: int = 1) -> float:
        """Earliest start ``>= t_s`` at which ``pads`` pads stay free for ``duration_s``.

        Only the asked time and the ends of later reservations can be the answer (occupancy only
        drops at an end), so those are tried in order; gaps between future reservations count.
        """
        cap = self.capacity(node_id)
        if pads > cap:
            raise ReservationError(f"node {node_id} has {cap} pads, {pads} asked")
        if duration_s < 0.0 or not math.isfinite(duration_s) or not math.isfinite(t_s):
            raise ReservationError(f"bad interval: start {t_s}, duration {duration_s}")
        if duration_s == 0.0:
            return t_s
        ends = sorted({r.end_s for r in self._overlapping(node_id, t_s, math.inf)})
        for s in (t_s, *ends):
            if self.peak(node_id, s, s + duration_s) + pads <= cap:
                return s
        raise AssertionError("unreachable: every reservation ends")  # pragma: no cover

    def reserve(self, reservation: Reservation) -> Reservation:
        """Add ``reservation``; :class:`ReservationError` if it would overbook its node."""
        r = reservation
        cap = self.capacity(r.node_id)
        if r.duration_s > 0.0 and self.peak(r.node_id, r.start_s, r.end_s) + r.pads > cap:
            raise ReservationError(
                f"node {r.node_id}: {r.pads} pad(s) over [{r.start_s:.1f}, {r.end_s:.1f}) s"
                f" would exceed its {cap} pads"
            )
        bisect.insort(self._by_node[r.node_id], r, key=_start)
        self._longest_s[r.node_id] = max(self._longest_s[r.node_id], r.duration_s)
        return r

    def release(self, reservation: Reservation) -> None:
        """Remove one reservation; :class:`ReservationError` if it is not in the table."""
        rows = self._by_node.get(reservation.node_id)
        if rows is None or reservation not in rows:
            raise ReservationError(f"no such reservation: {reservation}")
        rows.remove(reservation)

    def release_all(self, reservations: Iterable[Reservation]) -> int:
        """Remove every reservation given that is still in the table; how many were."""
        n = 0
        for r in reservations:
            rows = self._by_node.get(r.node_id)
            if rows is not None and r in rows:
                rows.remove(r)
                n += 1
        return n

    def busy_pad_s(self, node_id: int, start_s: float, end_s: float) -> float:
        """Pad-seconds held at ``node_id`` within ``[start_s, end_s)``."""
        return sum(
            r.pads * max(0.0, min(r.end_s, end_s) - max(r.start_s, start_s))
            for r in self._overlapping(node_id, start_s, end_s)
        )


def _start(r: Reservation) -> float:
    return r.start_s
