"""Offline simulator: fly composed legs against the *true* failures.

The loop is the live leader's loop (see ``docs/composition.md``)::

    state = MissionState.start(request)
    while not state.at_destination:
        leg = composer.next_leg(state, predictor.predict(state))
        outcome = fly_leg(...)            # live: the swarm flies, lands, recharges
        state = state.after_leg(leg, outcome.arrival_s, outcome.node_s, outcome.battery_pct)

so a composer makes the same decisions offline and live for the same states and predictions.
What the simulator adds is the ground truth: per drone a true :class:`Degradation` (or none),
which may differ from what the predictor says. Energy comes from the energy model
(:func:`~companion.core.severity.consumption_pct_per_s`, i.e. ``power_w``), charging is a full
recharge with first-come-first-served pad batches, a drone whose battery reaches 0 before the
node is a hard failure (mission failed), and the delivery is classified early / late /
non-simultaneous by :func:`~companion.core.taxonomy.delivery_outcome`.

Failure model of the experiments (:class:`FailureModel`, all draws seeded per request)
-------------------------------------------------------------------------------------
* with probability ``failure_prob`` a request's swarm has soft-failing drones: one, or two with
  probability ``two_failures_prob`` (when the swarm has two or more drones);
* each failing drone's true onset is uniform in ``onset_fraction`` × the request's nominal
  delivery time (mission seconds) and its true consumption multiplier uniform in
  ``multiplier_range``;
* the initial prediction misses a true failure with probability ``miss_prob``; otherwise it is
  the truth with Gaussian onset noise (``onset_noise_s``) and log-normal noise on
  ``multiplier - 1`` (``multiplier_noise``); each healthy drone gets a false alarm with
  probability ``false_alarm_prob`` (random onset and multiplier from the same ranges);
* re-prediction at each node (:class:`ScenarioPredictor`): a failure that has begun by take-off
  is observed, so it is predicted exactly from then on; a predicted failure whose time has
  passed without being observed is withdrawn; other predictions stand. Predictions reach the
  composers as :class:`~companion.core.forecast.FailureForecast` made at the state's mission
  time (``ttf_s = max(0, onset - now)``, the degradation's multiplier): no conversion.

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> from companion.core.compose import HeuristicComposer, NoFailurePredictor
>>> from companion.core.requests import generate_requests, RequestParams
>>> net = default_network()
>>> req = generate_requests(net, PAPER_PROFILE, RequestParams(n_requests=1, seed=7))[0]
>>> res = run_mission(HeuristicComposer(net, PAPER_PROFILE), net, PAPER_PROFILE, req,
...                   NoFailurePredictor(), (None,) * len(req.packages_kg))
>>> res.success, res.outcome in ("on_time", "early", "late")
(True, True)
"""

from __future__ import annotations

import itertools
import math
import random
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from companion.core.compose.base import (
    Composer,
    CompositionError,
    Degradation,
    FlightModel,
    Leg,
    MissionState,
    NodeTime,
    Predictor,
    depletion_time_s,
    node_time,
    phases_consumption_pct,
)
from companion.core.compose.risk import ForecastSpread
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.forecast import FailureForecast
from companion.core.model import Request
from companion.core.requests import RequestError, validate_request
from companion.core.skyway import SkywayNetwork
from companion.core.taxonomy import delivery_outcome

DEFAULT_RHO_S = 60.0
"""Simultaneity threshold ρ: the latest and earliest package may arrive this far apart."""


@dataclass(frozen=True)
class FailureModel:
    """How true and predicted soft failures are drawn (see the module docstring)."""

    failure_prob: float = 0.6
    two_failures_prob: float = 0.4
    onset_fraction: tuple[float, float] = (0.0, 1.0)
    multiplier_range: tuple[float, float] = (1.2, 2.0)
    miss_prob: float = 0.1
    onset_noise_s: float = 60.0
    multiplier_noise: float = 0.15
    false_alarm_prob: float = 0.05

    def __post_init__(self) -> None:
        for name in ("failure_prob", "two_failures_prob", "miss_prob", "false_alarm_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        lo, hi = self.multiplier_range
        if not 1.0 <= lo <= hi:
            raise ValueError(f"multiplier range must satisfy 1 <= lo <= hi, got {lo}, {hi}")
        a, b = self.onset_fraction
        if not 0.0 <= a <= b:
            raise ValueError(f"onset fraction must satisfy 0 <= lo <= hi, got {a}, {b}")
        if self.onset_noise_s < 0.0 or self.multiplier_noise < 0.0:
            raise ValueError("noise levels must be >= 0")

    def exact(self) -> FailureModel:
        """The same true failures, predicted perfectly (no noise, misses or false alarms)."""
        return FailureModel(
            self.failure_prob,
            self.two_failures_prob,
            self.onset_fraction,
            self.multiplier_range,
            0.0,
            0.0,
            0.0,
            0.0,
        )


@dataclass(frozen=True)
class FailureScenario:
    """One request's true failures and the initial predictions of them, one entry per drone."""

    true: tuple[Degradation | None, ...]
    predicted: tuple[Degradation | None, ...]


def draw_scenario(
    model: FailureModel, request: Request, nominal_s: float, seed: int
) -> FailureScenario:
    """Draw a request's scenario; depends only on ``(seed, request_id)`` (order independent)."""
    rng = random.Random(f"failures:{seed}:{request.request_id}")
    n = len(request.packages_kg)
    span = max(nominal_s, 1.0)
    lo_k, hi_k = model.multiplier_range
    lo_f, hi_f = model.onset_fraction

    def draw_true() -> Degradation:
        return Degradation(rng.uniform(lo_f, hi_f) * span, rng.uniform(lo_k, hi_k))

    true: list[Degradation | None] = [None] * n
    if rng.random() < model.failure_prob:
        count = 2 if n >= 2 and rng.random() < model.two_failures_prob else 1
        for i in sorted(rng.sample(range(n), count)):
            true[i] = draw_true()
    predicted: list[Degradation | None] = []
    for t in true:
        if t is None:
            predicted.append(draw_true() if rng.random() < model.false_alarm_prob else None)
            continue
        if rng.random() < model.miss_prob:
            predicted.append(None)
            continue
        onset = max(0.0, t.onset_s + rng.gauss(0.0, model.onset_noise_s))
        extra = (t.multiplier - 1.0) * math.exp(rng.gauss(0.0, model.multiplier_noise))
        predicted.append(Degradation(onset, 1.0 + extra))
    return FailureScenario(tuple(true), tuple(predicted))


def draw_calibrated_scenario(
    model: FailureModel,
    request: Request,
    nominal_s: float,
    seed: int,
    spread: ForecastSpread,
) -> FailureScenario:
    """A scenario whose true failures are drawn *around the predictions* with ``spread``.

    Which drones fail, the miss and false-alarm draws and the ranges are those of ``model``;
    but here the prediction comes first (onset uniform over the nominal delivery time,
    multiplier uniform in the range) and the truth is its calibrated quantile at a uniform
    random probability: ``onset = spread.ttf_quantile_s(predicted onset, u1)``, ``multiplier =
    spread.multiplier_quantile(predicted multiplier, u2)``. So a composer planning on quantile
    ``Q`` of the same spread (:class:`~companion.core.compose.risk.RiskComposer`) sees the true
    onset before its plan's onset with probability ``Q`` at the source. ``model``'s Gaussian
    noise levels are not used. Seeded from ``(seed, request_id)`` only (order independent).
    """
    rng = random.Random(f"failures-calibrated:{seed}:{request.request_id}")
    n = len(request.packages_kg)
    span = max(nominal_s, 1.0)
    lo_k, hi_k = model.multiplier_range
    lo_f, hi_f = model.onset_fraction

    def draw() -> Degradation:
        return Degradation(rng.uniform(lo_f, hi_f) * span, rng.uniform(lo_k, hi_k))

    failing: set[int] = set()
    if rng.random() < model.failure_prob:
        count = 2 if n >= 2 and rng.random() < model.two_failures_prob else 1
        failing = set(rng.sample(range(n), count))
    true: list[Degradation | None] = []
    predicted: list[Degradation | None] = []
    for i in range(n):
        if i not in failing:
            true.append(None)
            predicted.append(draw() if rng.random() < model.false_alarm_prob else None)
            continue
        p = draw()
        missed = rng.random() < model.miss_prob
        onset = max(0.0, spread.ttf_quantile_s(p.onset_s, rng.random()))
        mult = max(1.0, spread.multiplier_quantile(p.multiplier, rng.random()))
        true.append(Degradation(onset, mult))
        predicted.append(None if missed else p)
    return FailureScenario(tuple(true), tuple(predicted))


class ScenarioPredictor:
    """The experiments' predictor: the scenario's predictions, re-predicted at each node."""

    def __init__(self, profile: DroneProfile, scenario: FailureScenario) -> None:
        self.profile = profile
        self.scenario = scenario

    def degradations(self, state: MissionState) -> tuple[Degradation | None, ...]:
        """What is predicted at ``state`` in mission-time form."""
        now = state.time_s
        out: list[Degradation | None] = []
        for t, p in zip(self.scenario.true, self.scenario.predicted, strict=True):
            if t is not None and t.onset_s <= now:
                out.append(t)  # observed: known exactly from now on
            elif p is not None and p.onset_s > now:
                out.append(p)
            else:
                out.append(None)  # nothing predicted, or predicted and not observed: withdrawn
        return tuple(out)

    def predict(self, state: MissionState) -> tuple[FailureForecast | None, ...]:
        """Per-drone forecasts made at ``state.time_s`` (drone ids 1..m, the request's order)."""
        now = state.time_s
        return tuple(
            None
            if d is None
            else FailureForecast(i + 1, max(0.0, d.onset_s - now), d.multiplier, now)
            for i, d in enumerate(self.degradations(state))
        )


@dataclass(frozen=True)
class LegOutcome:
    """What really happened on one leg."""

    departure_s: float
    arrival_s: float
    battery_pct: tuple[float, ...]
    node: NodeTime
    hard_failure: tuple[int, float] | None  # (drone index, mission time battery hit 0)


def fly_leg(
    profile: DroneProfile,
    net: SkywayNetwork,
    state: MissionState,
    leg: Leg,
    true: Sequence[Degradation | None],
) -> LegOutcome:
    """Fly ``leg`` from ``state`` against the true degradations, pad to pad (take-off, climb,
    acceleration, cruise phases, braking, descent and landing of ``leg.flight``), and (not at
    the destination) recharge fully with pad batches."""
    depart = state.time_s + leg.wait_before_s
    arrival = depart + leg.travel_s
    battery: list[float] = []
    hard: tuple[int, float] | None = None
    for i, (p, b, d) in enumerate(zip(state.payloads_kg, state.battery_pct, true, strict=True)):
        left = b - phases_consumption_pct(profile, p, leg.phases, depart, d, leg.flight)
        battery.append(left)
        if left < 0.0:
            t0 = depletion_time_s(profile, p, b, leg.phases, depart, d, leg.flight)
            at = depart + (t0 if t0 is not None else leg.travel_s)
            if hard is None or at < hard[1]:
                hard = (i, at)
    if hard is not None or leg.to_node == state.request.destination_node:
        nt = NodeTime(0.0, 0.0, 0.0)
    else:
        nt = node_time(profile, battery, net.node(leg.to_node).pads)
    return LegOutcome(depart, arrival, tuple(battery), nt, hard)


@dataclass(frozen=True)
class MissionResult:
    """One request flown by one approach.

    ``success``: the swarm reached the destination without a hard failure (the paper's
    "successful request"); ``on_time``: successful, inside the window and simultaneous.
    ``outcome`` is one of ``on_time``, ``early``, ``late``, ``non_simultaneous``,
    ``hard_failure``, ``rejected`` (bad request), ``no_route`` (composition failed).
    """

    request_id: int
    approach: str
    success: bool
    on_time: bool
    delivery_s: float | None
    exec_ms: float
    outcome: str
    reason: str
    route: tuple[int, ...]
    legs: tuple[Leg, ...]

    @property
    def stops(self) -> int:
        """Landings before the destination."""
        return max(0, len(self.legs) - 1)


def check_request(
    net: SkywayNetwork,
    profile: DroneProfile,
    request: Request,
    reserve_pct: float = LANDING_RESERVE_PCT,
    flight: FlightPhases | None = DEFAULT_PHASES,
) -> str | None:
    """Why ``request`` cannot be served at all (``None`` if it can be attempted).

    Unknown or unreachable nodes, payloads over the limits, a window already past, or a payload
    so heavy that no route has every segment within the loaded drone's healthy range (each leg
    flown with ``flight``'s take-off, climb and landing: the composers' phases).
    """
    try:
        validate_request(net, profile, request)
    except RequestError as exc:
        return str(exc)
    if request.window.end_s <= 0.0:
        return f"request {request.request_id}: delivery window already past"
    fm = FlightModel(net, profile, reserve_pct=reserve_pct, flight=flight)
    reach = fm.max_range_m(request.packages_kg)
    seen = {request.source_node}
    todo = deque([request.source_node])
    while todo:
        u = todo.popleft()
        if u == request.destination_node:
            return None
        for w in fm.neighbours(u):
            if w not in seen and fm.segment_m(u, w) <= reach:
                seen.add(w)
                todo.append(w)
    heaviest = max(request.packages_kg)
    return (
        f"request {request.request_id}: the swarm cannot carry {heaviest:.2f} kg to node "
        f"{request.destination_node} (no route with every segment within {reach:.0f} m)"
    )


def run_mission(
    composer: Composer,
    net: SkywayNetwork,
    profile: DroneProfile,
    request: Request,
    predictor: Predictor,
    true: Sequence[Degradation | None],
    rho_s: float = DEFAULT_RHO_S,
    clock: Callable[[], float] | None = None,
    max_legs: int | None = None,
    flight: FlightPhases | None = DEFAULT_PHASES,
) -> MissionResult:
    """Serve ``request`` with ``composer``: compose, fly against ``true``, repeat.

    ``clock`` (for example ``time.process_time``) times the composer's calls; without it the
    execution time is reported as 0. Bad requests and composition errors give a failed result
    with a reason, never an exception. Every leg is flown with the phases its composer planned
    (:attr:`Leg.flight`); ``flight`` is what the request check (:func:`check_request`) assumes:
    give the composer's (``composer_within``'s ``phases_within(DEFAULT_PHASES, env)``) when it
    plans within an envelope.
    """
    name = composer.name

    def failed(
        outcome: str,
        reason: str,
        exec_ms: float = 0.0,
        route: tuple[int, ...] = (),
        legs: tuple[Leg, ...] = (),
    ) -> MissionResult:
        return MissionResult(
            request.request_id, name, False, False, None, exec_ms, outcome, reason, route, legs
        )

    why = check_request(net, profile, request, flight=flight)
    if why is not None:
        return failed("rejected", why)
    if len(true) != len(request.packages_kg):
        return failed("rejected", f"request {request.request_id}: true failures do not match")
    limit = max_legs if max_legs is not None else 4 * len(net.nodes)
    state = MissionState.start(request)
    route: list[int] = [request.source_node]
    legs: list[Leg] = []
    exec_s = 0.0
    while not state.at_destination:
        if len(legs) >= limit:
            return failed(
                "no_route",
                f"no progress after {limit} legs",
                exec_s * 1e3,
                tuple(route),
                tuple(legs),
            )
        predictions = predictor.predict(state)
        t0 = clock() if clock else 0.0
        try:
            leg = composer.next_leg(state, predictions)
        except CompositionError as exc:
            return failed("no_route", str(exc), exec_s * 1e3, tuple(route), tuple(legs))
        finally:
            exec_s += (clock() - t0) if clock else 0.0
        bad = invalid_leg(net, state, leg)
        if bad:
            return failed("no_route", bad, exec_s * 1e3, tuple(route), tuple(legs))
        legs.append(leg)
        route.extend(leg.path[1:])
        out = fly_leg(profile, net, state, leg, true)
        if out.hard_failure is not None:
            i, at = out.hard_failure
            return failed(
                "hard_failure",
                f"drone {i + 1} battery depleted at {at:.0f} s before node {leg.to_node}",
                exec_s * 1e3,
                tuple(route),
                tuple(legs),
            )
        state = state.after_leg(leg, out.arrival_s, out.node.total_s, out.battery_pct)
    arrival = state.time_s
    w = request.window
    verdict = delivery_outcome([arrival] * len(request.packages_kg), w.start_s, w.end_s, rho_s)
    outcome = "on_time" if verdict.success else verdict.reasons[0]
    return MissionResult(
        request.request_id,
        name,
        True,
        verdict.success,
        arrival,
        exec_s * 1e3,
        outcome,
        ", ".join(verdict.reasons),
        tuple(route),
        tuple(legs),
    )


def invalid_leg(net: SkywayNetwork, state: MissionState, leg: Leg) -> str:
    """Why a composer's ``leg`` cannot be flown from ``state`` (``""``: it can)."""
    if leg.path[0] != state.node_id or len(leg.path) < 2:
        return f"composer returned a leg from node {leg.path[0]}, swarm is at {state.node_id}"
    g = net.graph
    for a, b in itertools.pairwise(leg.path):
        if not g.has_edge(a, b):
            return f"composer returned a leg over a missing segment {a}-{b}"
    return ""
