"""The fleet day: K swarms serve a stream of orders on one network, sharing the nodes' pads.

An event-driven loop over all swarms in time order (day time: seconds since the day's start).
Each mission is the single-swarm loop of :func:`companion.core.sim.run_mission` — the same
composer calls, the same flight core (:func:`~companion.core.sim.fly_leg` against the true
failures, :class:`~companion.core.sim.ScenarioPredictor` re-predicting at each node) — cut at
its take-offs and landings so that the swarms interleave. What the fleet adds is the pads:

* ``fcfs`` (the paper's rule across swarms): nothing is booked ahead; a swarm that lands takes
  the pads left by swarms that landed before it (in time order) and waits for the rest. Its
  composer plans as if it were alone.
* ``reserve``: at each take-off the swarm re-plans with the composer seeing the shared table
  (:class:`~companion.core.fleet.pads.FleetPads` in :attr:`MissionState.pads`, so a node's
  waiting time is part of its node time), and books the pads of its next planned stop
  (``reserve_stops``; ``None``: every stop of the expected route) for its expected arrival and
  charge times; the wait it will have at its next stop is known before it departs. On landing
  the booking is replaced by the real one (real arrival, real batteries), so a late or more
  depleted swarm may still wait.

A swarm is dispatched to the oldest waiting order as soon as it is free (lowest swarm id
first), fully charged at the order's source (repositioning is not modelled); after a delivery
it is busy for ``turnaround_s`` more (return, new packages), after a hard failure it is out for
the day. An order's window counts from its arrival, so a dispatch delay shortens it. Pads are
held only while drones charge (a drone waiting for the window stands off the pads).

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> from companion.core.compose import make_composer
>>> from companion.core.requests import generate_requests, RequestParams
>>> from companion.core.fleet.arrivals import Order
>>> net = default_network()
>>> reqs = generate_requests(net, PAPER_PROFILE, RequestParams(n_requests=4, seed=3))
>>> orders = [Order(r, 60.0 * i) for i, r in enumerate(reqs)]
>>> res = run_fleet(orders, [None] * 4, make_composer("heuristic", net, PAPER_PROFILE), net,
...                 PAPER_PROFILE, FleetConfig(swarms=2))
>>> [(o.outcome, o.swarm, round(o.queue_s)) for o in res.outcomes]  # two swarms, four orders
[('on_time', 0, 0), ('on_time', 1, 0), ('late', 1, 2970), ('late', 0, 3984)]
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from companion.core.charging import schedule_charging
from companion.core.compose.base import (
    Composer,
    CompositionError,
    Degradation,
    Leg,
    MissionState,
    NoFailurePredictor,
    Predictor,
    expected_route,
)
from companion.core.energy import DroneProfile
from companion.core.fleet.arrivals import Order
from companion.core.fleet.pads import FleetPads, book_charging
from companion.core.fleet.reservations import Reservation, ReservationTable
from companion.core.model import DeliveryWindow
from companion.core.sim import (
    DEFAULT_RHO_S,
    FailureScenario,
    LegOutcome,
    ScenarioPredictor,
    check_request,
    fly_leg,
    invalid_leg,
)
from companion.core.skyway import SkywayNetwork
from companion.core.taxonomy import delivery_outcome

PAD_POLICIES: tuple[str, ...] = ("fcfs", "reserve")
"""First come first served at landing, or reservations made at take-off."""


@dataclass(frozen=True)
class FleetConfig:
    """How the fleet runs (everything but the orders, network and composer)."""

    swarms: int = 100
    pads: str = "reserve"
    turnaround_s: float = 600.0
    rho_s: float = DEFAULT_RHO_S
    max_legs: int | None = None
    reserve_stops: int | None = 1
    """``reserve``: book this many planned stops ahead (``None``: every stop of the plan; 1, the
    next stop only, chosen on seed 1700 and confirmed on 1701-1703: ``docs/fleet.md``)."""

    def __post_init__(self) -> None:
        if self.swarms < 1:
            raise ValueError(f"a fleet needs at least one swarm, got {self.swarms}")
        if self.pads not in PAD_POLICIES:
            raise ValueError(f"pads policy must be one of {', '.join(PAD_POLICIES)}")
        if self.turnaround_s < 0.0:
            raise ValueError(f"turnaround must be >= 0 s, got {self.turnaround_s}")
        if self.reserve_stops is not None and self.reserve_stops < 1:
            raise ValueError(f"reserve at least one stop ahead, got {self.reserve_stops}")


@dataclass(frozen=True)
class StopRecord:
    """One recharge stop as flown: day times, the node time expected at take-off and the real
    one, and the part of it spent waiting for pads held by other swarms."""

    node_id: int
    arrival_s: float
    planned_node_s: float
    node_s: float
    alone_node_s: float

    @property
    def wait_others_s(self) -> float:
        """Node time beyond what the swarm alone would have needed."""
        return max(0.0, self.node_s - self.alone_node_s)


@dataclass(frozen=True)
class FleetOutcome:
    """One order: who served it, when, and how it ended (outcomes as in
    :class:`~companion.core.sim.MissionResult`)."""

    request_id: int
    swarm: int | None
    order_s: float
    dispatch_s: float | None
    delivery_s: float | None
    outcome: str
    success: bool
    on_time: bool
    reason: str
    legs: int
    stops: tuple[StopRecord, ...] = ()

    @property
    def queue_s(self) -> float:
        """Time the order waited for a free swarm."""
        return 0.0 if self.dispatch_s is None else self.dispatch_s - self.order_s

    @property
    def wait_others_s(self) -> float:
        """Waiting for other swarms' pads over all stops."""
        return sum(s.wait_others_s for s in self.stops)


@dataclass(frozen=True)
class FleetResult:
    """The day: one outcome per order (by request id) and the pads' final occupancy."""

    config: FleetConfig
    outcomes: tuple[FleetOutcome, ...]
    reservations: tuple[Reservation, ...]
    pads_by_node: tuple[tuple[int, int], ...]
    end_s: float

    def utilisation(self, span_s: float | None = None) -> dict[int, float]:
        """Per node: pad-seconds charged / (pads × span), span the day's length (``end_s``)."""
        span = span_s if span_s is not None else max(self.end_s, 1e-9)
        busy = dict.fromkeys((n for n, _ in self.pads_by_node), 0.0)
        for r in self.reservations:
            busy[r.node_id] += r.pads * max(0.0, min(r.end_s, span) - r.start_s)
        return {n: busy[n] / (pads * span) for n, pads in self.pads_by_node}


@dataclass
class _Mission:
    order: Order
    swarm: int
    dispatch_s: float
    state: MissionState
    predictor: Predictor
    true: tuple[Degradation | None, ...]
    legs: list[Leg] = field(default_factory=list)
    stops: list[StopRecord] = field(default_factory=list)
    booked: list[Reservation] = field(default_factory=list)
    flying: tuple[Leg, LegOutcome] | None = None


_FREE, _LAND, _ORDER, _READY = range(4)  # order of events at the same instant


class _Day:
    def __init__(
        self,
        orders: Sequence[Order],
        scenarios: Sequence[FailureScenario | None],
        composer: Composer,
        net: SkywayNetwork,
        profile: DroneProfile,
        cfg: FleetConfig,
    ) -> None:
        if len(orders) != len(scenarios):
            raise ValueError(f"{len(orders)} orders but {len(scenarios)} failure scenarios")
        self.orders, self.scenarios = orders, scenarios
        self.composer, self.net, self.profile, self.cfg = composer, net, profile, cfg
        self.pads = {n.node_id: n.pads for n in net.nodes}
        self.table = ReservationTable(self.pads)
        self.limit = cfg.max_legs if cfg.max_legs is not None else 4 * len(net.nodes)
        self.heap: list[tuple[float, int, int, int]] = []
        self.seq = itertools.count()
        self.free = list(range(cfg.swarms))
        self.queue: deque[int] = deque()
        self.missions: dict[int, _Mission] = {}
        self.done: dict[int, FleetOutcome] = {}
        self.end_s = 0.0

    def push(self, t: float, kind: int, ref: int) -> None:
        heapq.heappush(self.heap, (t, kind, next(self.seq), ref))

    def run(self) -> FleetResult:
        for i, o in enumerate(self.orders):
            self.push(o.arrival_s, _ORDER, i)
        while self.heap:
            t, kind, _, ref = heapq.heappop(self.heap)
            self.end_s = max(self.end_s, t)
            if kind == _ORDER:
                self.queue.append(ref)
                self.dispatch(t)
            elif kind == _FREE:
                heapq.heappush(self.free, ref)
                self.dispatch(t)
            elif kind == _READY:
                self.take_off(t, ref)
            else:
                self.land(t, ref)
        reservations = tuple(
            r for n in self.table.nodes() for r in self.table.reservations(n) if r.duration_s > 0
        )
        outcomes = tuple(self.done[o.request.request_id] for o in self.orders)
        return FleetResult(
            self.cfg,
            tuple(sorted(outcomes, key=lambda o: o.request_id)),
            reservations,
            tuple(sorted(self.pads.items())),
            self.end_s,
        )

    def dispatch(self, t: float) -> None:
        while self.queue and self.free:
            i = self.queue.popleft()
            order, scen = self.orders[i], self.scenarios[i]
            req = order.request
            why = check_request(self.net, self.profile, req)
            if why is not None:
                self.finish_order(order, None, None, None, "rejected", why, 0)
                continue
            swarm = heapq.heappop(self.free)
            lag = t - order.arrival_s
            w = req.window
            shifted = replace(req, window=DeliveryWindow(w.start_s - lag, w.end_s - lag))
            pads = FleetPads(self.table, self.profile, t, swarm)
            state = replace(
                MissionState.start(shifted), pads=pads if self.cfg.pads == "reserve" else None
            )
            predictor: Predictor
            true: tuple[Degradation | None, ...]
            if scen is None:
                predictor, true = NoFailurePredictor(), (None,) * len(req.packages_kg)
            else:
                predictor, true = ScenarioPredictor(self.profile, scen), scen.true
            self.missions[i] = _Mission(order, swarm, t, state, predictor, true)
            self.push(t, _READY, i)

    def finish_order(
        self,
        order: Order,
        m: _Mission | None,
        delivery_s: float | None,
        success: bool | None,
        outcome: str,
        reason: str,
        legs: int,
    ) -> None:
        rid = order.request.request_id
        self.done[rid] = FleetOutcome(
            rid,
            None if m is None else m.swarm,
            order.arrival_s,
            None if m is None else m.dispatch_s,
            delivery_s,
            outcome,
            bool(success),
            outcome == "on_time",
            reason,
            legs,
            () if m is None else tuple(m.stops),
        )

    def fail(self, t: float, i: int, outcome: str, reason: str, lost: bool = False) -> None:
        m = self.missions.pop(i)
        self.table.release_all(m.booked)
        self.finish_order(m.order, m, None, False, outcome, reason, len(m.legs))
        if not lost:
            self.push(t + self.cfg.turnaround_s, _FREE, m.swarm)

    def take_off(self, t: float, i: int) -> None:
        m = self.missions[i]
        reserve = self.cfg.pads == "reserve"
        if reserve:
            self.table.release_all(m.booked)
            m.booked = []
        if len(m.legs) >= self.limit:
            self.fail(t, i, "no_route", f"no progress after {self.limit} legs")
            return
        state = m.state
        try:
            leg = self.composer.next_leg(state, m.predictor.predict(state))
        except CompositionError as exc:
            self.fail(t, i, "no_route", str(exc))
            return
        bad = invalid_leg(self.net, state, leg)
        if bad:
            self.fail(t, i, "no_route", bad)
            return
        if reserve:
            self.book_plan(m, leg)
        out = fly_leg(self.profile, self.net, state, leg, m.true)
        m.legs.append(leg)
        if out.hard_failure is not None:
            d, at = out.hard_failure
            why = f"drone {d + 1} battery depleted at {at:.0f} s before node {leg.to_node}"
            self.fail(m.dispatch_s + at, i, "hard_failure", why, lost=True)
            return
        m.flying = (leg, out)
        self.push(m.dispatch_s + out.arrival_s, _LAND, i)

    def book_plan(self, m: _Mission, leg: Leg) -> None:
        """Reserve the pads of every planned stop (the expected route from this take-off)."""
        plan = [leg]
        after = m.state.after_leg(
            leg, leg.expected_arrival_s, leg.expected_node_s, leg.expected_battery_pct
        )
        ahead = self.cfg.reserve_stops
        more = self.limit if ahead is None else ahead - 1
        if more > 0 and not after.at_destination:
            with contextlib.suppress(CompositionError):  # else book what is planned; it re-plans
                plan += expected_route(self.composer, m.predictor, after, max_legs=more)
        fp = m.state.pads
        assert isinstance(fp, FleetPads)
        dest = m.state.request.destination_node
        for lg in plan:
            if lg.to_node == dest:
                break
            times = fp.charge_times_s(lg.expected_battery_pct)
            when = m.dispatch_s + lg.expected_arrival_s
            m.booked += book_charging(self.table, lg.to_node, when, times, m.swarm).reservations

    def land(self, t: float, i: int) -> None:
        m = self.missions[i]
        assert m.flying is not None
        leg, out = m.flying
        m.flying = None
        req = m.state.request
        if leg.to_node == req.destination_node:
            self.missions.pop(i)
            self.table.release_all(m.booked)
            w = req.window
            n = len(req.packages_kg)
            verdict = delivery_outcome([out.arrival_s] * n, w.start_s, w.end_s, self.cfg.rho_s)
            outcome = "on_time" if verdict.success else verdict.reasons[0]
            reason = ", ".join(verdict.reasons)
            self.finish_order(m.order, m, t, True, outcome, reason, len(m.legs))
            self.push(t + self.cfg.turnaround_s, _FREE, m.swarm)
            return
        mine = [r for r in m.booked if r.node_id == leg.to_node]
        self.table.release_all(mine)
        m.booked = [r for r in m.booked if r.node_id != leg.to_node]
        fp = FleetPads(self.table, self.profile, m.dispatch_s, m.swarm)
        times = fp.charge_times_s(out.battery_pct)
        booking = book_charging(self.table, leg.to_node, t, times, m.swarm)
        alone = schedule_charging(times, self.pads[leg.to_node]).makespan_s
        m.stops.append(StopRecord(leg.to_node, t, leg.expected_node_s, booking.makespan_s, alone))
        m.state = m.state.after_leg(leg, out.arrival_s, booking.makespan_s, out.battery_pct)
        self.push(m.dispatch_s + m.state.time_s, _READY, i)


def run_fleet(
    orders: Sequence[Order],
    scenarios: Sequence[FailureScenario | None],
    composer: Composer,
    net: SkywayNetwork,
    profile: DroneProfile,
    cfg: FleetConfig = FleetConfig(),
) -> FleetResult:
    """Serve ``orders`` (``scenarios[i]``: order ``i``'s true and predicted failures; ``None``:
    none, predicted none) with ``cfg.swarms`` swarms flown by ``composer``.

    Deterministic: the same inputs give the same result. Bad requests are ``rejected``,
    composition errors ``no_route``: neither stops the day.
    """
    return _Day(orders, scenarios, composer, net, profile, cfg).run()
