"""The leader's mission logic (pure): states for the composer, predictions, the next leg.

How the live leader feeds the composer (the choice that makes live and offline agree)
------------------------------------------------------------------------------------
Exactly like :func:`companion.core.sim.run_mission`: the state the next leg is composed from is
``state.after_leg(leg, out.arrival_s, out.node.total_s, out.battery_pct)`` with
``out = fly_leg(profile, net, state, leg, known)`` — the *planned* arrival, battery and node time
from the energy model, not the measured ones — where ``known`` are the soft failures the swarm
knows of when it lands: the ones confirmed from energy in flight (onset and multiplier as
measured), or with the oracle predictor the scenario's true ones. Measured times are reported
(the delivery report shows both), but decisions never depend on telemetry timing, so the same
scenario gives the same decisions live and offline.

Forecasts at a node (``predictor = "model"``): a confirmed failure is known exactly (a
:class:`~companion.core.forecast.FailureForecast` with the measured onset and multiplier); else
the drone's latest forecast from its status (:attr:`companion.app.protocol.Status.forecast`, as
its predictor made it) counts when it is within ``horizon_s`` as made
(:meth:`~companion.core.forecast.FailureForecast.gated`; 0 = forecasts are reported but not acted
upon), aged to the composition time (:meth:`~companion.core.forecast.FailureForecast.aged`) —
the one place either happens — and goes to the composer as it is. A predicted failure whose time
passed without being confirmed is withdrawn, noted as a correction, and that drone's forecasts
are not acted upon again in this mission (the paper's "failures not occurring as predicted").
With ``predictor = "oracle"`` the forecasts are the scenario's truth
(:class:`companion.core.sim.ScenarioPredictor` with exact predictions), as in the sim.

Planning on a pessimistic quantile (``[swarm] risk_q``): the composer is called through
:func:`companion.core.compose.risk.with_risk` (a :class:`~companion.core.compose.risk.RiskComposer`
around whichever composer is current, also after an envelope rebuild), so it sees every forecast
at risk level ``risk_q`` of the calibrated spread; the plan records the point forecasts, and the
offline simulator given the same wrapper and those forecasts composes the same legs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

from companion.app.protocol import Plan, PlannedLeg, Status
from companion.core.compose import Composer, Decision, Degradation, Leg, MissionState
from companion.core.compose.base import leg_travel_s
from companion.core.compose.risk import ForecastSpread, with_risk
from companion.core.compose.wording import mission_clock
from companion.core.energy import DroneProfile
from companion.core.forecast import FailureForecast
from companion.core.model import Request
from companion.core.plan_within import capped_leg
from companion.core.sim import FailureScenario, ScenarioPredictor, fly_leg
from companion.core.skyway import SkywayNetwork


def leg_from_planned(p: PlannedLeg, request: Request) -> Leg:
    """A :class:`Leg` good for :func:`companion.core.sim.fly_leg` (expectations are not kept)."""
    phases = p.speed_phases
    n = len(request.packages_kg)
    return Leg(
        from_node=p.path[0],
        to_node=p.path[-1],
        path=p.path,
        phases=phases,
        wait_before_s=p.wait_before_s,
        decision=Decision(p.decision),
        reason=p.reason,
        distance_m=sum(ph.distance_m for ph in phases),
        expected_battery_pct=(0.0,) * n,
        expected_charge_s=0.0,
        expected_pad_wait_s=0.0,
        expected_node_s=0.0,
        expected_arrival_s=p.expected_arrival_s,
        feasible=True,
        planned_route=p.planned_route,
    )


class MissionLeader:
    """Composes legs for the swarm.

    Parameters
    ----------
    truth_vehicle : per-drone (onset vehicle s, multiplier) or None
        Only with the oracle predictor: the scenario's true soft failures in vehicle time.
    risk_q, spread : float and ForecastSpread, optional
        Plan on the ``risk_q``-quantile of ``spread`` (``None``: the point forecasts).
    """

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        composer: Composer,
        request: Request,
        drone_ids: Sequence[int],
        *,
        oracle: bool = False,
        truth_vehicle: Sequence[tuple[float, float] | None] = (),
        horizon_s: float = 0.0,
        risk_q: float | None = None,
        spread: ForecastSpread | None = None,
    ) -> None:
        self.risk_q = risk_q
        self.spread = spread
        with_risk(composer, risk_q, spread)  # a bad risk level or a missing spread: ValueError
        self.net = net
        self.profile = profile
        self.composer = composer
        self.request = request
        self.drone_ids = tuple(drone_ids)
        self.oracle = oracle
        self.truth_vehicle = tuple(truth_vehicle) or (None,) * len(self.drone_ids)
        self.horizon_s = horizon_s
        self.distrusted: set[int] = set()
        self.expected_battery_pct: tuple[float, ...] = ()
        """Each drone's battery at arrival as the last composed leg expected it (%)."""
        self.speed_cap_m_s: float | None = None
        """The speed the swarm was measured to fly at most (:mod:`companion.app.plan_hold`):
        the leg flown is re-timed at it (``None``: every drone held its plan)."""

    def initial_plan(self, leader: int) -> Plan:
        """No leg yet: the swarm at its source."""
        s = MissionState.start(self.request)
        return Plan(leader, (), s.node_id, s.time_s, s.battery_pct, s.visited, (), None)

    def truth_mission(self, t0_vehicle_s: float) -> tuple[Degradation | None, ...]:
        """The oracle's true failures in mission time."""
        out: list[Degradation | None] = []
        for t in self.truth_vehicle:
            out.append(None if t is None else Degradation(t[0] - t0_vehicle_s, t[1]))
        return tuple(out)

    def _confirmed(
        self, statuses: Mapping[int, Status], t0: float
    ) -> tuple[Degradation | None, ...]:
        out: list[Degradation | None] = []
        for d in self.drone_ids:
            s = statuses.get(d)
            if s is None or s.failure is None:
                out.append(None)
            else:
                onset = s.failure[0] - t0
                out.append(Degradation(onset, max(1.0, s.failure[1])))
        return tuple(out)

    def known(self, statuses: Mapping[int, Status], t0: float) -> tuple[Degradation | None, ...]:
        """Failures the swarm knows of (truth with the oracle, else confirmed from energy)."""
        return self.truth_mission(t0) if self.oracle else self._confirmed(statuses, t0)

    def forecasts(
        self,
        state: MissionState,
        statuses: Mapping[int, Status],
        t0: float,
        previous: PlannedLeg | None,
    ) -> tuple[tuple[FailureForecast | None, ...], tuple[str, ...]]:
        """Per-drone forecasts for composing from ``state`` (aged to it) and the corrections."""
        if self.oracle:
            truth = self.truth_mission(t0)
            sp = ScenarioPredictor(self.profile, FailureScenario(truth, truth))
            ids = self.drone_ids
            return tuple(
                None
                if f is None
                else replace(f, drone_id=ids[i], made_at_vehicle_s=t0 + state.time_s)
                for i, f in enumerate(sp.predict(state))
            ), ()
        confirmed = self._confirmed(statuses, t0)
        notes: list[str] = []
        out: list[FailureForecast | None] = []
        now_vehicle = t0 + state.time_s
        for i, d in enumerate(self.drone_ids):
            c = confirmed[i]
            if c is not None:
                ttf = max(0.0, c.onset_s - state.time_s)
                out.append(FailureForecast(d, ttf, c.multiplier, now_vehicle))
                continue
            if previous is not None and i < len(previous.forecasts):
                before = previous.forecasts[i]
                depart = previous.expected_arrival_s - leg_travel_s(previous.speed_phases)
                made_at = depart - previous.wait_before_s
                passed = before is not None and made_at + before[0] <= state.time_s
                if before is not None and passed and d not in self.distrusted:
                    self.distrusted.add(d)
                    notes.append(
                        f"drone {d}: the failure predicted for {mission_clock(made_at + before[0])}"
                        " did not occur; withdrawn, and the model's predictions for this drone are"
                        " no longer acted upon in this mission"
                    )
            st = statuses.get(d)
            f = None if st is None or d in self.distrusted else st.forecast
            g = None if f is None else f.gated(self.horizon_s)
            out.append(None if g is None else g.aged(now_vehicle))
        return tuple(out), tuple(notes)

    def advance(self, plan: Plan, statuses: Mapping[int, Status]) -> Plan:
        """After the last leg has been flown: the state at its end node (sim arithmetic)."""
        leg_p = plan.current
        if leg_p is None or plan.t0_vehicle_s is None:
            return plan
        state = plan.state(self.request)
        if state.node_id == leg_p.path[-1]:
            return plan  # already advanced
        leg = capped_leg(leg_from_planned(leg_p, self.request), self.speed_cap_m_s)
        out = fly_leg(self.profile, self.net, state, leg, self.known(statuses, plan.t0_vehicle_s))
        nxt = state.after_leg(leg, out.arrival_s, out.node.total_s, out.battery_pct)
        return replace(
            plan,
            state_node=nxt.node_id,
            state_time_s=nxt.time_s,
            state_battery_pct=nxt.battery_pct,
            state_visited=nxt.visited,
            state_planned_route=nxt.planned_route,
            done=nxt.at_destination,
        )

    @property
    def planner(self) -> Composer:
        """The current composer, wrapped in a ``RiskComposer`` when ``risk_q`` is set."""
        return with_risk(self.composer, self.risk_q, self.spread)

    def next_plan(
        self,
        plan: Plan,
        leader: int,
        statuses: Mapping[int, Status],
        now_vehicle_s: float,
    ) -> Plan:
        """Advance past the flown leg and compose the next one (or mark the mission done)."""
        plan = self.advance(plan, statuses)
        plan = replace(plan, leader=leader)
        if plan.done:
            return plan
        t0 = plan.t0_vehicle_s if plan.t0_vehicle_s is not None else now_vehicle_s
        state = plan.state(self.request)
        planned = self._compose(state, statuses, t0, plan)
        return replace(plan, legs=(*plan.legs, planned), t0_vehicle_s=t0)

    def _compose(
        self, state: MissionState, statuses: Mapping[int, Status], t0: float, plan: Plan
    ) -> PlannedLeg:
        """The composer's next leg from ``state`` as broadcast (with the take-off time of a
        leg to the destination)."""
        preds, notes = self.forecasts(state, statuses, t0, plan.current)
        leg = self.planner.next_leg(state, preds)
        self.expected_battery_pct = leg.expected_battery_pct  # the report's "planned" battery
        pairs = tuple(None if p is None else (p.ttf_s, p.multiplier) for p in preds)
        takeoff = state.time_s + leg.wait_before_s if state_is_last(state, leg) else None
        return PlannedLeg.from_leg(len(plan.legs), leg, pairs, notes, takeoff)

    def recompose(
        self,
        plan: Plan,
        leader: int,
        statuses: Mapping[int, Status],
        node_id: int,
        battery_pct: Sequence[float],
        now_vehicle_s: float,
    ) -> Plan:
        """After a vehicle change (:mod:`companion.app.recompose`): the rest of the delivery
        composed from the drones' actual state, ``node_id`` and ``battery_pct`` at the time
        now, by the same composer as at every node; the plan's state becomes that state (the
        next :meth:`advance` goes on from it). Raises ``ValueError`` as :meth:`next_plan`.
        """
        t0 = plan.t0_vehicle_s if plan.t0_vehicle_s is not None else now_vehicle_s
        visited = plan.state_visited
        if not visited or visited[-1] != node_id:
            visited = (*visited, node_id)
        state = MissionState(
            self.request, node_id, max(0.0, now_vehicle_s - t0), tuple(battery_pct), visited, ()
        )
        base = replace(
            plan,
            leader=leader,
            state_node=state.node_id,
            state_time_s=state.time_s,
            state_battery_pct=state.battery_pct,
            state_visited=state.visited,
            state_planned_route=(),
            t0_vehicle_s=t0,
        )
        planned = self._compose(state, statuses, t0, base)
        return replace(base, legs=(*plan.legs, planned))


def state_is_last(state: MissionState, leg: Leg) -> bool:
    """Whether ``leg`` (composed from ``state``) lands at the request's destination."""
    return leg.to_node == state.request.destination_node


class ReplayPredictor:
    """The forecasts a live leader composed each leg with, replayed into
    :func:`companion.core.sim.run_mission` (its predictor protocol): call ``k`` returns leg
    ``k``'s recorded ``(ttf_s, multiplier)`` per drone (``None`` = no failure) as forecasts
    made at the state's time, so the offline simulator composes from exactly what the live
    leader knew."""

    def __init__(self, legs: Sequence[Sequence[tuple[float, float] | None]]) -> None:
        self.legs = [tuple(leg) for leg in legs]
        self.calls = 0

    def predict(self, state: MissionState) -> tuple[FailureForecast | None, ...]:
        """The next recorded leg's forecasts (none beyond the recording)."""
        k = self.calls
        self.calls += 1
        n = len(state.payloads_kg)
        if k >= len(self.legs):
            return (None,) * n
        rec = self.legs[k]
        out: list[FailureForecast | None] = []
        for i in range(n):
            p = rec[i] if i < len(rec) else None
            out.append(None if p is None else FailureForecast(i + 1, p[0], p[1], state.time_s))
        return tuple(out)
