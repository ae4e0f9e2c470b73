"""SDaaS values (the paper's Definitions 1 and 2) as immutable, typed records.

Examples
--------
>>> swarm = Swarm.fresh(node_id=3, payloads_kg=(0.5, 1.0))
>>> swarm.size, swarm.battery_pct
(2, (100.0, 100.0))
>>> swarm.with_battery((80.0, 70.0)).min_battery_pct
70.0
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Swarm:
    """The swarm ``S``: its drones, their battery levels and payloads, and its current node."""

    drone_ids: tuple[int, ...]
    battery_pct: tuple[float, ...]
    payloads_kg: tuple[float, ...]
    node_id: int

    def __post_init__(self) -> None:
        n = len(self.drone_ids)
        if n == 0:
            raise ValueError("a swarm needs at least one drone")
        if len(self.battery_pct) != n or len(self.payloads_kg) != n:
            raise ValueError("drone_ids, battery_pct and payloads_kg must have the same length")

    @classmethod
    def fresh(cls, node_id: int, payloads_kg: tuple[float, ...]) -> Swarm:
        """A fully charged swarm of ``len(payloads_kg)`` drones numbered 1..m."""
        n = len(payloads_kg)
        return cls(tuple(range(1, n + 1)), (100.0,) * n, tuple(payloads_kg), node_id)

    @property
    def size(self) -> int:
        """Number of drones."""
        return len(self.drone_ids)

    @property
    def min_battery_pct(self) -> float:
        """The lowest battery level in the swarm."""
        return min(self.battery_pct)

    def with_battery(self, battery_pct: tuple[float, ...]) -> Swarm:
        """A copy with new battery levels."""
        return replace(self, battery_pct=tuple(battery_pct))

    def at(self, node_id: int) -> Swarm:
        """A copy located at ``node_id``."""
        return replace(self, node_id=node_id)


@dataclass(frozen=True)
class ServiceFunction:
    """``F``: the delivery function of a swarm on one segment."""

    dist_m: float
    travel_s: float
    charge_s: float
    wait_s: float

    @property
    def total_s(self) -> float:
        """Travel plus node time."""
        return self.travel_s + self.charge_s + self.wait_s


@dataclass(frozen=True)
class Service:
    """An SDaaS service ``<SDaaS_id, S, F>``: a swarm serving ``from_node -> to_node``."""

    service_id: str
    swarm: Swarm
    from_node: int
    to_node: int
    speed_m_s: float
    function: ServiceFunction


@dataclass(frozen=True)
class DeliveryWindow:
    """``T = <st, et>`` in seconds after the swarm leaves its source."""

    start_s: float
    end_s: float

    def __post_init__(self) -> None:
        if not self.end_s > self.start_s:
            raise ValueError(f"window end {self.end_s} must be after its start {self.start_s}")


@dataclass(frozen=True)
class Request:
    """An SDaaS request ``<R_id, beta, P, T>``; ``source_node`` is where the swarm starts."""

    request_id: int
    source_node: int
    destination_node: int
    packages_kg: tuple[float, ...]
    window: DeliveryWindow

    @property
    def total_payload_kg(self) -> float:
        """Sum of the package weights."""
        return sum(self.packages_kg)

    def swarm(self) -> Swarm:
        """The fully charged swarm that serves this request: one package per drone."""
        return Swarm.fresh(self.source_node, self.packages_kg)
