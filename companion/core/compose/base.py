"""Composition interface, plan types and the flight arithmetic shared by composers and the sim.

The composers are incremental: at each node the swarm lands at (and at the source) the leader
calls :meth:`Composer.next_leg` with the current :class:`MissionState` and the per-drone
:class:`~companion.core.forecast.FailureForecast` of that moment (aged to ``state.time_s``:
``ttf_s`` counts from then), flies the returned :class:`Leg`, recharges, and calls again. The
offline simulator (:mod:`companion.core.sim`) makes exactly the same calls, so live and offline
runs take the same route and speed decisions for the same states and forecasts.

Time is *mission time*: seconds since the swarm left its source. A predicted or true soft failure
is held internally as a :class:`Degradation` ``(onset_s, multiplier)``: from mission time
``onset_s`` on the drone consumes ``multiplier`` times its default rate, at any speed (the failure
persists across recharges). :func:`degradations_from_forecasts` reads it off the forecasts
without conversion: ``onset_s = state.time_s + ttf_s``, the forecast's multiplier.

Examples
--------
>>> from companion.core.forecast import FailureForecast
>>> from companion.core.model import DeliveryWindow
>>> s = MissionState.start(Request(1, 0, 5, (0.5,), DeliveryWindow(0.0, 900.0)))
>>> s = replace(s, time_s=20.0)
>>> degradations_from_forecasts(s, (FailureForecast(1, 80.0, 1.5, 20.0),))
(Degradation(onset_s=100.0, multiplier=1.5),)
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Protocol

import networkx as nx

from companion.core.charging import recharge_times_s, schedule_charging
from companion.core.compose.cost_to_go import backward_graph, cost_to_go_s
from companion.core.compose.wording import mission_clock
from companion.core.energy import (
    LANDING_RESERVE_PCT,
    DroneProfile,
    energy_per_metre_j_m,
    kmh_to_m_s,
)
from companion.core.flight_phases import (
    DEFAULT_PHASES,
    FlightPhases,
    after_cruise,
    before_cruise,
    leg_overhead_pct,
    overhead_s,
)
from companion.core.forecast import FailureForecast
from companion.core.model import Request
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import SkywayNetwork

SPEEDS_KMH: tuple[float, ...] = tuple(float(v) for v in range(70, 121, 5))
"""The discrete speed set every composer chooses from (70..120 km/h, step 5; base 105 is in it)."""


WAIT_MARGIN_S = 1e-3
"""Added to every wait for the window so float rounding never makes an arrival early."""


class CompositionError(ValueError):
    """A composer cannot produce a leg (for example the swarm is already at its destination)."""


class Decision(enum.Enum):
    """What the composer decided for a leg."""

    MAINTAIN = "maintain"
    SLOW_DOWN = "slow_down"
    SPEED_UP = "speed_up"
    MIN_ENERGY = "min_energy"
    OPTIMAL = "optimal"


@dataclass(frozen=True)
class Degradation:
    """A soft failure in mission time: consumption × ``multiplier`` from ``onset_s`` on."""

    onset_s: float
    multiplier: float

    def __post_init__(self) -> None:
        if math.isnan(self.onset_s):
            raise ValueError("onset must not be NaN")
        if not self.multiplier >= 1.0:
            raise ValueError(f"multiplier must be >= 1, got {self.multiplier}")


@dataclass(frozen=True)
class SpeedPhase:
    """One constant-speed part of a leg."""

    duration_s: float
    speed_m_s: float

    @property
    def distance_m(self) -> float:
        """Distance flown in this phase."""
        return self.duration_s * self.speed_m_s


@dataclass(frozen=True)
class Leg:
    """One composed flight: take off at ``from_node`` (after ``wait_before_s``), overfly the inner
    nodes of ``path`` without landing, land at ``to_node``.

    ``phases`` are the cruise phases over the whole distance, timed from the start of the cruise
    (the top of the climb); ``flight`` is the take-off/climb/acceleration and
    braking/descent/landing profile around them (:mod:`companion.core.flight_phases`; ``None``:
    cruise only), so :attr:`travel_s` is pad to pad.

    ``expected_*`` are the composer's expectations under its predictions: battery of each drone at
    arrival, charging makespan and pad waiting at ``to_node`` (0 at the destination), node time
    (the charging makespan; landing and take-off are part of the legs) and arrival in mission
    time. ``planned_route`` is the rest of the route the composer intends after ``to_node`` (a
    hint that the next state carries; composers that follow a fixed route use it).
    """

    from_node: int
    to_node: int
    path: tuple[int, ...]
    phases: tuple[SpeedPhase, ...]
    wait_before_s: float
    decision: Decision
    reason: str
    distance_m: float
    expected_battery_pct: tuple[float, ...]
    expected_charge_s: float
    expected_pad_wait_s: float
    expected_node_s: float
    expected_arrival_s: float
    feasible: bool
    planned_route: tuple[int, ...] = ()
    flight: FlightPhases | None = DEFAULT_PHASES

    @property
    def travel_s(self) -> float:
        """Pad-to-pad flight time of the leg (excluding the wait before it)."""
        return leg_travel_s(self.phases, self.flight)

    @property
    def cruise_s(self) -> float:
        """Time of the cruise phases alone."""
        return sum(p.duration_s for p in self.phases)

    @property
    def stops_skipped(self) -> int:
        """Nodes overflown without landing."""
        return len(self.path) - 2

    @property
    def speeds_kmh(self) -> tuple[float, ...]:
        """The phases' speeds in km/h (for display)."""
        return tuple(round(p.speed_m_s * 3.6, 1) for p in self.phases)


@dataclass(frozen=True)
class MissionState:
    """Where the swarm is when the composer is asked for the next leg.

    ``time_s`` is the mission time at which the swarm is ready to leave ``node_id`` (after any
    recharge), ``battery_pct`` the drones' levels then, ``visited`` every node passed so far.
    """

    request: Request
    node_id: int
    time_s: float
    battery_pct: tuple[float, ...]
    visited: tuple[int, ...]
    planned_route: tuple[int, ...] = ()
    pads: PadSchedule | None = field(default=None, compare=False, repr=False)
    """Pads shared with other swarms (the fleet, :mod:`companion.core.fleet`): when given, the
    composers' node times come from it (waiting for pads held by others included); ``None``: the
    node's pads are all free for this swarm, as in the paper."""

    @classmethod
    def start(cls, request: Request) -> MissionState:
        """A fully charged swarm at the request's source at mission time 0."""
        n = len(request.packages_kg)
        return cls(request, request.source_node, 0.0, (100.0,) * n, (request.source_node,))

    @property
    def payloads_kg(self) -> tuple[float, ...]:
        """One package per drone."""
        return self.request.packages_kg

    @property
    def at_destination(self) -> bool:
        """True once the swarm has landed at the destination."""
        return self.node_id == self.request.destination_node

    def after_leg(
        self, leg: Leg, arrival_s: float, node_s: float, battery_at_arrival_pct: Sequence[float]
    ) -> MissionState:
        """The state after flying ``leg``, landing at ``arrival_s`` with ``battery_at_arrival_pct``
        and recharging fully for ``node_s`` (no recharge at the destination)."""
        at_dest = leg.to_node == self.request.destination_node
        n = len(self.battery_pct)
        battery = tuple(battery_at_arrival_pct) if at_dest else (100.0,) * n
        return replace(
            self,
            node_id=leg.to_node,
            time_s=arrival_s + (0.0 if at_dest else node_s),
            battery_pct=battery,
            visited=self.visited + leg.path[1:],
            planned_route=leg.planned_route,
        )


class PadSchedule(Protocol):
    """Node time at a node whose pads other swarms share (the fleet's reservation view)."""

    def node_time(self, node_id: int, arrival_s: float, battery_pct: Sequence[float]) -> NodeTime:
        """Charging makespan from landing at mission time ``arrival_s``, waiting included."""
        ...


class Predictor(Protocol):
    """Per-drone failure forecasts at a node (``None`` = no failure predicted)."""

    def predict(self, state: MissionState) -> tuple[FailureForecast | None, ...]:
        """Forecasts for ``state``, aged to it (``ttf_s`` counted from ``state.time_s``)."""
        ...


class Composer(Protocol):
    """An incremental composer: one :class:`Leg` per call."""

    name: str

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        """The next leg from ``state`` given the current forecasts (aged to ``state.time_s``)."""
        ...


class NoFailurePredictor:
    """Predicts no failure for any drone (the no-failure baseline)."""

    def predict(self, state: MissionState) -> tuple[FailureForecast | None, ...]:
        """All ``None``."""
        return (None,) * len(state.battery_pct)


def expected_route(
    composer: Composer, predictor: Predictor, state: MissionState, max_legs: int = 1000
) -> list[Leg]:
    """The whole route the composer expects from ``state``: the same ``next_leg`` calls, each
    state advanced as the leg expects (for display and planning; the live loop re-plans at every
    node with the real state). Stops early if ``max_legs`` is reached."""
    legs: list[Leg] = []
    while not state.at_destination and len(legs) < max_legs:
        leg = composer.next_leg(state, predictor.predict(state))
        legs.append(leg)
        state = state.after_leg(
            leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct
        )
    return legs


# --- forecast -> degradation ------------------------------------------------------------------


def degradations_from_forecasts(
    state: MissionState, forecasts: Sequence[FailureForecast | None]
) -> tuple[Degradation | None, ...]:
    """One mission-time degradation per drone from forecasts aged to ``state.time_s``: onset
    ``state.time_s + ttf_s`` with the forecast's multiplier; raise ``ValueError`` on a length
    mismatch."""
    if len(forecasts) != len(state.battery_pct):
        raise ValueError(
            f"{len(forecasts)} forecasts for a swarm of {len(state.battery_pct)} drones"
        )
    return tuple(
        None if f is None else Degradation(state.time_s + f.ttf_s, f.multiplier) for f in forecasts
    )


# --- flight arithmetic shared by composers and the simulator -----------------------------------


def leg_travel_s(
    phases: Sequence[SpeedPhase], flight: FlightPhases | None = DEFAULT_PHASES
) -> float:
    """Pad-to-pad time of a leg: the cruise ``phases`` plus the take-off/climb/acceleration and
    braking/descent/landing of ``flight`` (``None``: the cruise alone)."""
    cruise = sum(p.duration_s for p in phases)
    if flight is None or not phases:
        return cruise
    return cruise + overhead_s(phases[0].speed_m_s, phases[-1].speed_m_s, flight)


def leg_blocks(
    profile: DroneProfile,
    payload_kg: float,
    phases: Sequence[SpeedPhase],
    flight: FlightPhases | None = DEFAULT_PHASES,
) -> tuple[tuple[float, float], ...]:
    """The leg as consecutive ``(duration_s, consumption %/s)`` blocks from take-off: the phase
    block before the cruise, the cruise phases, the phase block after it (without ``flight``:
    the cruise phases only). Within the phase blocks the energy is spread evenly."""
    cruise = tuple(
        (ph.duration_s, consumption_pct_per_s(profile, ph.speed_m_s, payload_kg)) for ph in phases
    )
    if flight is None or not phases:
        return cruise
    pre = before_cruise(profile, payload_kg, phases[0].speed_m_s, flight)
    post = after_cruise(profile, payload_kg, phases[-1].speed_m_s, flight)
    return (
        (pre.duration_s, pre.pct(profile) / pre.duration_s if pre.duration_s > 0 else 0.0),
        *cruise,
        (post.duration_s, post.pct(profile) / post.duration_s if post.duration_s > 0 else 0.0),
    )


def phases_consumption_pct(
    profile: DroneProfile,
    payload_kg: float,
    phases: Sequence[SpeedPhase],
    depart_s: float,
    degradation: Degradation | None,
    flight: FlightPhases | None = None,
) -> float:
    """Battery share one drone uses flying ``phases`` from mission time ``depart_s`` (with
    ``flight``: the whole leg, take-off to touchdown; without: the cruise phases alone)."""
    f = math.inf if degradation is None else degradation.onset_s - depart_s
    k = 1.0 if degradation is None else degradation.multiplier
    total = 0.0
    t = 0.0
    for duration, rate in leg_blocks(profile, payload_kg, phases, flight):
        end = t + duration
        total += rate * duration
        if k != 1.0:
            total += (k - 1.0) * rate * max(0.0, end - max(t, f))
        t = end
    return total


def depletion_time_s(
    profile: DroneProfile,
    payload_kg: float,
    battery_pct: float,
    phases: Sequence[SpeedPhase],
    depart_s: float,
    degradation: Degradation | None,
    flight: FlightPhases | None = None,
) -> float | None:
    """Seconds after departure (take-off with ``flight``, cruise start without) at which the
    battery reaches 0 (None if never)."""
    f = math.inf if degradation is None else degradation.onset_s - depart_s
    k = 1.0 if degradation is None else degradation.multiplier
    left = battery_pct
    t = 0.0
    for duration, rate in leg_blocks(profile, payload_kg, phases, flight):
        end = t + duration
        if rate <= 0.0:
            t = end
            continue
        cut = min(max(f, t), end)  # healthy part [t, cut), degraded part [cut, end)
        healthy = rate * (cut - t)
        if healthy >= left:
            return t + left / rate
        left -= healthy
        degraded = k * rate * (end - cut)
        if degraded >= left:
            return cut + left / (k * rate)
        left -= degraded
        t = end
    return None


@dataclass(frozen=True)
class NodeTime:
    """Expected time at a node: the charging makespan (with pad batches).

    Landing and take-off are not node time: they are phases of the legs
    (:mod:`companion.core.flight_phases`), paid once per leg.
    """

    charge_s: float
    pad_wait_s: float
    total_s: float


def node_time(profile: DroneProfile, battery_pct: Sequence[float], pads: int) -> NodeTime:
    """Full recharge of every drone at a node with ``pads`` pads (FCFS batches)."""
    sched = schedule_charging(recharge_times_s(profile, [max(0.0, b) for b in battery_pct]), pads)
    return NodeTime(sched.makespan_s, sched.swarm_wait_s, sched.makespan_s)


def phases_for(
    distance_m: float, speed_m_s: float, switch_s: float | None = None, base_m_s: float = 0.0
) -> tuple[SpeedPhase, ...]:
    """Constant ``speed_m_s``, or ``base_m_s`` until ``switch_s`` then ``speed_m_s``."""
    if switch_s is None or switch_s <= 0.0 or base_m_s <= 0.0 or base_m_s == speed_m_s:
        return (SpeedPhase(distance_m / speed_m_s, speed_m_s),)
    d1 = base_m_s * switch_s
    if d1 >= distance_m:
        return (SpeedPhase(distance_m / base_m_s, base_m_s),)
    return (SpeedPhase(switch_s, base_m_s), SpeedPhase((distance_m - d1) / speed_m_s, speed_m_s))


def min_energy_speed_in(profile: DroneProfile, speeds_m_s: Sequence[float]) -> float:
    """The speed of ``speeds_m_s`` with the least energy per metre at the profile's reference
    payload (ties: the slower): the airframe's *minimum-energy speed* as the paper uses it (its
    greedy baseline flies it; section V), taken within the speed set the composers choose from.

    The ``paper`` profile is calibrated so that this is its 70 km/h (``min_speed_m_s``); for the
    ``phantom3`` profile, whose ``min_speed_m_s`` (3 m/s) is the airframe's slowest speed and not
    its most economical one, it is the set's speed nearest its 47 km/h optimum.

    Examples
    --------
    >>> from companion.core.energy import PAPER_PROFILE, PHANTOM3_PROFILE, kmh_to_m_s
    >>> v = min_energy_speed_in(PAPER_PROFILE, [kmh_to_m_s(k) for k in SPEEDS_KMH])
    >>> v == PAPER_PROFILE.min_speed_m_s
    True
    >>> set48 = [kmh_to_m_s(k * 0.48) for k in SPEEDS_KMH]  # 33.6..57.6 km/h
    >>> round(min_energy_speed_in(PHANTOM3_PROFILE, set48) * 3.6, 1)
    48.0
    """
    if not speeds_m_s:
        raise ValueError("the speed set is empty")
    payload = profile.reference_payload_kg
    return min(sorted(speeds_m_s), key=lambda v: energy_per_metre_j_m(profile, v, payload))


class FlightModel:
    """Network, profile, speed set and leg phase profile shared by the composers, with small
    per-request caches. Every leg is flown pad to pad: ``flight``'s take-off, climb and
    acceleration before its cruise phases, braking, descent and landing after them."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        self.net = net
        self.profile = profile
        self.speeds_m_s: tuple[float, ...] = tuple(sorted(kmh_to_m_s(v) for v in speeds_kmh))
        self.reserve_pct = reserve_pct
        self.flight = flight
        self.base_m_s = profile.base_speed_m_s
        self.max_m_s = max(self.speeds_m_s)
        self.min_energy_m_s = min_energy_speed_in(profile, self.speeds_m_s)
        """The greedy's speed: the set's minimum-energy speed (:func:`min_energy_speed_in`)."""
        self.overhead_min_s = min(self.overhead_s(v, v) for v in self.speeds_m_s)
        """Least time the phases add to any leg (a lower bound per leg)."""
        self._graph = net.graph
        self._pads = {n.node_id: n.pads for n in net.nodes}
        self._ctg: dict[tuple[int, tuple[float, ...]], list[float]] = {}
        self._backward = backward_graph(net)

    def pads(self, node_id: int) -> int:
        """Charging pads at a node."""
        return self._pads[node_id]

    def overhead_s(self, first_m_s: float, last_m_s: float) -> float:
        """Time the phases add to a leg cruising from ``first_m_s`` to ``last_m_s``."""
        return 0.0 if self.flight is None else overhead_s(first_m_s, last_m_s, self.flight)

    def before_s(self, first_m_s: float) -> float:
        """Time from take-off to the start of the cruise phases (as the composers plan it)."""
        if self.flight is None:
            return 0.0
        return before_cruise(self.profile, 0.0, first_m_s, self.flight).duration_s

    def leg_time_s(self, distance_m: float, speed_m_s: float) -> float:
        """Pad-to-pad time of a leg of ``distance_m`` at one constant cruise speed."""
        return distance_m / speed_m_s + self.overhead_s(speed_m_s, speed_m_s)

    def segment_m(self, a: int, b: int) -> float:
        """Segment length (the graph's edge attribute)."""
        return float(self._graph.edges[a, b]["length_m"])

    def neighbours(self, node_id: int) -> list[int]:
        """Adjacent nodes, sorted."""
        return sorted(self._graph.adj[node_id])

    def remaining_lb_s(self, node_id: int, dest: int, payloads_kg: Sequence[float]) -> float:
        """Admissible lower bound on the time still needed from ``node_id`` (fully charged) to
        ``dest``: the shortest graph distance ``d`` at top speed, plus the recharging the
        heaviest-consuming drone needs at its most economical speed beyond one battery
        (``max(0, d·e_min − usable)`` at the charger power), plus the least phase time of one
        leg for each of the fewest legs that implies (one more than the stops). Failures only add
        to it."""
        d = _dest_distances(self.net, dest).get(node_id, math.inf)
        if not math.isfinite(d):
            return math.inf
        if d <= 0.0:
            return 0.0
        usable = 100.0 - self.reserve_pct
        need = d * _min_pct_per_m(self.profile, tuple(payloads_kg), self.speeds_m_s)
        extra = max(0.0, need - usable)
        charge = extra / 100.0 * self.profile.battery_capacity_j / self.profile.charger_power_w
        stops = max(0, math.ceil(need / usable - 1e-9) - 1)
        return d / self.max_m_s + charge + (stops + 1) * self.overhead_min_s

    def remaining_estimate_s(self, node_id: int, dest: int, payloads_kg: Sequence[float]) -> float:
        """Estimate of the time still needed from ``node_id`` (fully charged) to ``dest``.

        It is the remaining time of a *failure-free* swarm flying at base speed and stopping
        (full recharge, pad batches) at every node of its best route: a backward Dijkstra from
        ``dest`` whose edge ``x→y`` costs the pad-to-pad leg time plus the node time at ``y``
        (none at ``dest``). Charging times are linear in the segment length plus a constant per
        leg (the phases' energy), so the makespans per metre and per leg for each pad count are
        computed once per swarm and added (exact when the same drone charges longest in both,
        as it does when one payload is the heaviest). The heuristics rank candidate next nodes
        by ``tt + nt + estimate``.
        """
        ix = self._backward.index.get(node_id)
        return math.inf if ix is None else self._cost_to_go(dest, tuple(payloads_kg))[ix]

    def _cost_to_go(self, dest: int, payloads: tuple[float, ...]) -> list[float]:
        """Per node index of :func:`~companion.core.compose.cost_to_go.backward_graph`: the
        estimate to ``dest`` (cached per destination and payloads; one search per request)."""
        key = (dest, payloads)
        hit = self._ctg.get(key)
        if hit is not None:
            return hit
        vb = self.base_m_s
        kappa = self.profile.battery_capacity_j / self.profile.charger_power_w / 100.0
        per_m = [consumption_pct_per_s(self.profile, vb, p) / vb * kappa for p in payloads]
        per_leg = [self._overhead_pct(p, vb) * kappa for p in payloads]
        counts = sorted(set(self._pads.values()))
        makespan_per_m = {k: schedule_charging(per_m, k).makespan_s for k in counts}
        makespan_per_leg = {k: schedule_charging(per_leg, k).makespan_s for k in counts}
        leg_fixed = self.overhead_s(vb, vb)
        g = self._backward
        ix = g.index.get(dest)
        if ix is None:
            dist = [math.inf] * len(g.ids)
        else:
            dist = cost_to_go_s(g, ix, vb, leg_fixed, makespan_per_leg, makespan_per_m)
        if len(self._ctg) > 256:
            self._ctg.clear()
        self._ctg[key] = dist
        return dist

    def min_pct_per_m(self, payloads_kg: Sequence[float]) -> float:
        """Battery share per metre of the heaviest-consuming drone at its most economical speed."""
        return _min_pct_per_m(self.profile, tuple(payloads_kg), self.speeds_m_s)

    def distance_to_dest_m(self, node_id: int, dest: int) -> float:
        """Shortest graph distance to ``dest`` (inf when unreachable)."""
        return _dest_distances(self.net, dest).get(node_id, math.inf)

    def max_range_m(self, payloads_kg: Sequence[float], battery_pct: float = 100.0) -> float:
        """Longest nonstop healthy leg of the whole swarm at its best speed, keeping the reserve
        after the phases' energy (the heaviest drone limits it; an upper bound: the phases are
        taken at their cheapest speed)."""
        best = math.inf
        for per_m, ov in _range_terms(
            self.profile, tuple(payloads_kg), self.speeds_m_s, self.flight
        ):
            best = min(best, max(0.0, battery_pct - self.reserve_pct - ov) / per_m)
        return best

    def _overhead_pct(self, payload_kg: float, speed_m_s: float) -> float:
        return _overhead_pct(self.profile, payload_kg, speed_m_s, speed_m_s, self.flight)

    def consumption(
        self,
        payloads_kg: Sequence[float],
        phases: Sequence[SpeedPhase],
        depart_s: float,
        degradations: Sequence[Degradation | None],
    ) -> tuple[float, ...]:
        """Per-drone battery share used flying ``phases``."""
        return tuple(
            phases_consumption_pct(self.profile, p, phases, depart_s, d, self.flight)
            for p, d in zip(payloads_kg, degradations, strict=True)
        )

    def build_leg(
        self,
        state: MissionState,
        path: Sequence[int],
        distance_m: float,
        phases: tuple[SpeedPhase, ...],
        degradations: Sequence[Degradation | None],
        decision: Decision,
        reason: str,
        wait_before_s: float = 0.0,
        planned_route: tuple[int, ...] = (),
    ) -> Leg:
        """A :class:`Leg` with its expected battery, node time and arrival."""
        depart = state.time_s + wait_before_s
        used = self.consumption(state.payloads_kg, phases, depart, degradations)
        battery = tuple(b - u for b, u in zip(state.battery_pct, used, strict=True))
        to = path[-1]
        arrival = depart + leg_travel_s(phases, self.flight)
        if to == state.request.destination_node:
            nt = NodeTime(0.0, 0.0, 0.0)
        elif state.pads is not None:
            nt = state.pads.node_time(to, arrival, battery)
        else:
            nt = node_time(self.profile, battery, self.pads(to))
        return Leg(
            from_node=path[0],
            to_node=to,
            path=tuple(path),
            phases=phases,
            wait_before_s=wait_before_s,
            decision=decision,
            reason=reason,
            distance_m=distance_m,
            expected_battery_pct=battery,
            expected_charge_s=nt.charge_s,
            expected_pad_wait_s=nt.pad_wait_s,
            expected_node_s=nt.total_s,
            expected_arrival_s=arrival,
            feasible=min(battery) >= self.reserve_pct - 1e-9,
            planned_route=planned_route,
            flight=self.flight,
        )

    def with_wait_if_early(
        self, state: MissionState, leg: Leg, degradations: Sequence[Degradation | None]
    ) -> Leg:
        """At the second-last node: do not arrive before the window opens.

        First the swarm waits before take-off (the paper's rule). If the later take-off would
        make the leg infeasible (a predicted failure then bites longer), it flies the leg at a
        constant speed (fastest first) with the wait that speed still needs; failing that, it
        waits as long as stays feasible (and arrives early).
        """
        if leg.to_node != state.request.destination_node or not leg.feasible:
            return leg
        start = state.request.window.start_s

        def variant(phases: tuple[SpeedPhase, ...], wait: float, note: str) -> Leg:
            return self.build_leg(
                state,
                leg.path,
                leg.distance_m,
                phases,
                degradations,
                leg.decision,
                f"{leg.reason}; {note}",
                wait_before_s=wait,
                planned_route=leg.planned_route,
            )

        early = start - leg.expected_arrival_s
        if early <= 0.0:
            return leg
        wait = leg.wait_before_s + early + WAIT_MARGIN_S
        waited = variant(
            leg.phases,
            wait,
            f"then wait {early:.0f} s before take-off (take-off at"
            f" {mission_clock(state.time_s + wait)}) so as not to arrive before the window opens"
            f" at {mission_clock(start)}",
        )
        if waited.feasible:
            return waited
        for v in reversed(self.speeds_m_s):
            ph = phases_for(leg.distance_m, v)
            wait = max(0.0, start - state.time_s - leg_travel_s(ph, self.flight) + WAIT_MARGIN_S)
            cand = variant(
                ph,
                wait,
                f"instead fly {v * 3.6:.0f} km/h and wait {wait:.0f} s before take-off, so as to"
                f" arrive once the window opens at {mission_clock(start)}",
            )
            if cand.feasible and cand.expected_arrival_s >= start - 1e-6:
                return cand
        lo, hi = 0.0, early
        for _ in range(30):
            mid = (lo + hi) / 2.0
            if variant(leg.phases, leg.wait_before_s + mid, "").feasible:
                lo = mid
            else:
                hi = mid
        if lo <= 0.0:
            return leg
        return variant(
            leg.phases,
            leg.wait_before_s + lo,
            f"then wait {lo:.0f} s before take-off (a longer wait"
            " would leave a drone short of its landing reserve)",
        )


@lru_cache(maxsize=256)
def _range_terms(
    profile: DroneProfile,
    payloads_kg: tuple[float, ...],
    speeds: tuple[float, ...],
    flight: FlightPhases | None,
) -> tuple[tuple[float, float], ...]:
    """Per drone: battery share per metre at its most economical speed, least phase share."""
    return tuple(
        (
            min(consumption_pct_per_s(profile, v, p) / v for v in speeds),
            min(_overhead_pct(profile, p, v, v, flight) for v in speeds),
        )
        for p in payloads_kg
    )


def _overhead_pct(
    profile: DroneProfile,
    payload_kg: float,
    first_m_s: float,
    last_m_s: float,
    flight: FlightPhases | None,
) -> float:
    if flight is None:
        return 0.0
    return leg_overhead_pct(profile, payload_kg, first_m_s, last_m_s, flight)


@lru_cache(maxsize=4096)
def _min_pct_per_m(
    profile: DroneProfile, payloads_kg: tuple[float, ...], speeds: tuple[float, ...]
) -> float:
    """Battery share per metre of the heaviest-consuming drone at its most economical speed."""
    return max(min(consumption_pct_per_s(profile, v, p) / v for v in speeds) for p in payloads_kg)


_DEST_CACHE: dict[tuple[int, int], tuple[SkywayNetwork, dict[int, float]]] = {}


def _dest_distances(net: SkywayNetwork, dest: int) -> dict[int, float]:
    key = (id(net), dest)
    hit = _DEST_CACHE.get(key)
    if hit is not None and hit[0] is net:
        return hit[1]
    if len(_DEST_CACHE) > 4096:
        _DEST_CACHE.clear()
    dist: dict[int, float] = nx.single_source_dijkstra_path_length(
        net.graph, dest, weight="length_m"
    )
    _DEST_CACHE[key] = (net, dist)
    return dist
