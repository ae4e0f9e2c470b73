"""Charging at skyway nodes: per-drone charge times and first-come-first-served pad batches.

When a swarm has more drones than free pads, the drones charge in batches and the others wait
(the paper's waiting time ``wt``). Each drone takes the earliest-free pad in arrival order.

Examples
--------
>>> s = schedule_charging([100.0, 50.0, 80.0], pads=2)
>>> s.start_s, s.end_s, s.makespan_s, s.wait_s
((0.0, 0.0, 50.0), (100.0, 50.0, 130.0), 130.0, (0.0, 0.0, 50.0))
>>> s.swarm_wait_s
30.0
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.energy import DroneProfile, charge_time_s


class ChargingError(ValueError):
    """Impossible charging inputs (no pads, negative times)."""


@dataclass(frozen=True)
class ChargeSchedule:
    """When each drone starts and finishes charging, relative to the swarm's arrival."""

    start_s: tuple[float, ...]
    end_s: tuple[float, ...]
    wait_s: tuple[float, ...]
    makespan_s: float

    @property
    def swarm_wait_s(self) -> float:
        """Extra node time caused by too few pads: makespan minus the longest single charge."""
        longest = max((e - s for s, e in zip(self.start_s, self.end_s, strict=True)), default=0.0)
        return self.makespan_s - longest


def schedule_charging(
    charge_times_s: Sequence[float], pads: int, pad_free_at_s: Sequence[float] = ()
) -> ChargeSchedule:
    """Schedule drones (in order) on ``pads`` pads, first come first served.

    ``pad_free_at_s`` optionally gives, per pad, when it becomes free (pads busy with other
    swarms); missing entries mean free now.
    """
    if pads < 1:
        raise ChargingError(f"a node needs at least one pad, got {pads}")
    if any(t < 0.0 for t in charge_times_s):
        raise ChargingError("charge times must be >= 0")
    free = [float(pad_free_at_s[i]) if i < len(pad_free_at_s) else 0.0 for i in range(pads)]
    heap = [(t, i) for i, t in enumerate(free)]
    heapq.heapify(heap)
    starts: list[float] = []
    ends: list[float] = []
    for ct in charge_times_s:
        t, pad = heapq.heappop(heap)
        starts.append(t)
        ends.append(t + ct)
        heapq.heappush(heap, (t + ct, pad))
    return ChargeSchedule(
        start_s=tuple(starts),
        end_s=tuple(ends),
        wait_s=tuple(starts),
        makespan_s=max(ends, default=0.0),
    )


def recharge_times_s(profile: DroneProfile, battery_pct: Sequence[float]) -> list[float]:
    """Time each drone needs from its battery level to 100 % at the profile's charger power."""
    return [
        charge_time_s(profile.battery_capacity_j, profile.charger_power_w, b / 100.0)
        for b in battery_pct
    ]


def node_time_s(
    profile: DroneProfile,
    battery_pct: Sequence[float],
    pads: int,
    overhead_s: float = 0.0,
) -> float:
    """Node time ``nt`` = charging makespan with pad batches (+ an optional fixed ``overhead_s``).

    Landing on and taking off from the pads is not node time: those are phases of the legs
    (:mod:`companion.core.flight_phases`), paid once per leg, so a stop costs its charging.
    """
    return overhead_s + schedule_charging(recharge_times_s(profile, battery_pct), pads).makespan_s
