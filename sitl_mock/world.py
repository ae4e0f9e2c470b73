"""The world a swarm shares: skyway nodes and their charging pads, first come first served.

A vehicle that lands within :attr:`World.land_radius_m` of a node *arrives* there: it takes a
free pad or joins the node's queue in arrival order. It charges only while it holds a pad. When
it takes off it *leaves*, releasing its pad (or queue place); the first vehicle waiting at that
node then takes the pad. Time is not kept here: vehicles call in as they step.

Examples
--------
>>> from companion.core.skyway import SkywayNetwork, SkywayNode
>>> net = SkywayNetwork(nodes=(SkywayNode(0, 40.0, -74.0, pads=1),), segments=())
>>> w = World(net)
>>> w.arrive(0, vehicle_id=1), w.arrive(0, vehicle_id=2)
(True, False)
>>> w.has_pad(2)
False
>>> w.leave(1)
>>> w.has_pad(2)
True
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from companion.core.skyway import SkywayNetwork, haversine_m


class WorldError(ValueError):
    """A request the world cannot honour (unknown node, vehicle already placed)."""


@dataclass(frozen=True)
class PadState:
    """Snapshot of one node's pads."""

    node_id: int
    pads: int
    holders: tuple[int, ...]
    waiting: tuple[int, ...]


class World:
    """Skyway nodes with pad occupancy shared by all vehicles of a swarm."""

    def __init__(self, network: SkywayNetwork, land_radius_m: float = 30.0) -> None:
        self.network = network
        self.land_radius_m = land_radius_m
        self._holders: dict[int, list[int]] = {}
        self._queues: dict[int, deque[int]] = {}
        self._at: dict[int, int] = {}
        # A coarse grid (about 0.01 deg cells) for nearest-node look-ups.
        self._grid: dict[tuple[int, int], list[int]] = {}
        for n in network.nodes:
            self._grid.setdefault(self._cell(n.lat_deg, n.lon_deg), []).append(n.node_id)

    @staticmethod
    def _cell(lat_deg: float, lon_deg: float) -> tuple[int, int]:
        return math.floor(lat_deg * 100.0), math.floor(lon_deg * 100.0)

    def nearest_node(self, lat_deg: float, lon_deg: float) -> tuple[int, float] | None:
        """The nearest node within :attr:`land_radius_m` and its distance, else ``None``."""
        ci, cj = self._cell(lat_deg, lon_deg)
        best: tuple[int, float] | None = None
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for node_id in self._grid.get((ci + di, cj + dj), ()):
                    n = self.network.node(node_id)
                    d = haversine_m(lat_deg, lon_deg, n.lat_deg, n.lon_deg)
                    if d <= self.land_radius_m and (best is None or d < best[1]):
                        best = (node_id, d)
        return best

    def arrive(self, node_id: int, vehicle_id: int) -> bool:
        """Vehicle lands at ``node_id``; returns True if it got a pad, False if it waits."""
        node = self.network.node(node_id)
        if vehicle_id in self._at:
            raise WorldError(f"vehicle {vehicle_id} is already at node {self._at[vehicle_id]}")
        self._at[vehicle_id] = node_id
        holders = self._holders.setdefault(node_id, [])
        if len(holders) < node.pads:
            holders.append(vehicle_id)
            return True
        self._queues.setdefault(node_id, deque()).append(vehicle_id)
        return False

    def leave(self, vehicle_id: int) -> None:
        """Vehicle takes off: release its pad or queue place (no-op if not at a node)."""
        node_id = self._at.pop(vehicle_id, None)
        if node_id is None:
            return
        holders = self._holders.get(node_id, [])
        queue = self._queues.get(node_id, deque())
        if vehicle_id in holders:
            holders.remove(vehicle_id)
            if queue:
                holders.append(queue.popleft())
        elif vehicle_id in queue:
            queue.remove(vehicle_id)

    def has_pad(self, vehicle_id: int) -> bool:
        """True if the vehicle holds a pad now."""
        node_id = self._at.get(vehicle_id)
        return node_id is not None and vehicle_id in self._holders.get(node_id, [])

    def node_of(self, vehicle_id: int) -> int | None:
        """The node the vehicle is landed at (pad or queue), else ``None``."""
        return self._at.get(vehicle_id)

    def pad_state(self, node_id: int) -> PadState:
        """Snapshot of the pads at one node."""
        node = self.network.node(node_id)
        return PadState(
            node_id,
            node.pads,
            tuple(self._holders.get(node_id, [])),
            tuple(self._queues.get(node_id, deque())),
        )
