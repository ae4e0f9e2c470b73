"""The paper's speed-based heuristic (section IV.C) and its next-node rule.

Speed decision for a flight of distance ``D`` leaving at mission time ``t0``
---------------------------------------------------------------------------
The flight is split into three equal time intervals at base speed (``T``: pad to pad at
``v_base``, take-off and landing included). Drones whose predicted failure begins before the
braking for the landing starts are *failing on the flight*; each gets its DLS from
:func:`companion.core.severity.drone_severity` at base speed (failure time counted from the
start of the cruise, which is where the speed phases are timed from). The *most severely
degraded* drone (highest DLS) gives the x axis: the interval its failure falls in (from
take-off). The y axis is its DLS when one drone fails, the SLS of all failing drones when
several do; low / mid / high by thirds. The figure of the paper is not available, so the table
is reconstructed from its text:

============  ===========  ===========  ==========
interval      low          mid          high
============  ===========  ===========  ==========
first         slow down    slow down    slow down
second        grey (up)    grey (slow)  slow down
third         speed up     speed up     slow down
============  ===========  ===========  ==========

* *slow down*: from the failure time on, the fastest speed below base whose consumption still
  takes every drone to the next node (keeping the landing reserve); if none does, the same from
  take-off; if still none, the minimum-energy speed (the leg is then flagged infeasible);
* *speed up*: from the failure time on, the fastest speed above base that still reaches the next
  node; otherwise maintain;
* *grey (up)*: speed up if the batteries permit, else maintain; *grey (slow)*: maintain, and slow
  down only when a drone could not reach the next node at base speed;
* no failure on the flight: base speed (slowed down only if a drone could not reach at base).

Speeds come from the discrete set :data:`~companion.core.compose.base.SPEEDS_KMH`.

Next node (documented choice)
-----------------------------
The paper picks "the neighbour that results in the least travel time and node time". On its own
that rule wanders, so the cost of a candidate ``w`` is ``tt(u→w) + nt(w) + estimate(w)`` with
``nt`` the full-recharge node time (charging makespan with pad batches; 0 at the destination;
``tt`` is pad to pad, take-off and landing included) and ``estimate`` the remaining time of a
failure-free swarm at base speed stopping at every node
(:meth:`FlightModel.remaining_estimate_s`). Nodes already visited are
excluded (fallback: all neighbours at a dead end). Feasible flights (every drone keeps the
landing reserve) are preferred; ties go to fewer hops, then lower ids. With lookahead ``k`` the
candidates are the shortest nonstop paths of 1..k+1 hops to each node (see
:mod:`companion.core.compose.lookahead`). Candidates are evaluated in order of a cheap lower
bound on their cost and the search stops once no remaining candidate can beat the best feasible
one, which keeps lookahead 2 at about a millisecond.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from companion.core.compose.base import (
    SPEEDS_KMH,
    CompositionError,
    Decision,
    Degradation,
    FlightModel,
    Leg,
    MissionState,
    SpeedPhase,
    degradations_from_forecasts,
    phases_for,
)
from companion.core.compose.wording import failing_reason, kmh, mission_clock
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.forecast import FailureForecast
from companion.core.severity import (
    DroneSeverity,
    SeverityLevel,
    drone_severity,
    severity_level,
    sls,
)
from companion.core.skyway import SkywayNetwork


class Cell(enum.Enum):
    """Regions of the speed-decision figure."""

    SLOW_DOWN = "slow down"
    SPEED_UP = "speed up"
    GREY_UP = "grey (speed up if the batteries permit)"
    GREY_SLOW = "grey (maintain unless a drone cannot reach)"


DECISION_TABLE: dict[tuple[int, SeverityLevel], Cell] = {
    (0, SeverityLevel.LOW): Cell.SLOW_DOWN,
    (0, SeverityLevel.MID): Cell.SLOW_DOWN,
    (0, SeverityLevel.HIGH): Cell.SLOW_DOWN,
    (1, SeverityLevel.LOW): Cell.GREY_UP,
    (1, SeverityLevel.MID): Cell.GREY_SLOW,
    (1, SeverityLevel.HIGH): Cell.SLOW_DOWN,
    (2, SeverityLevel.LOW): Cell.SPEED_UP,
    (2, SeverityLevel.MID): Cell.SPEED_UP,
    (2, SeverityLevel.HIGH): Cell.SLOW_DOWN,
}
"""(interval 0/1/2, severity level) -> region, reconstructed from the paper's text."""


@dataclass(frozen=True)
class SpeedChoice:
    """A speed decision for one flight."""

    decision: Decision
    reason: str
    phases: tuple[SpeedPhase, ...]


def heuristic_speed(
    fm: FlightModel,
    state: MissionState,
    distance_m: float,
    depart_s: float,
    degradations: Sequence[Degradation | None],
) -> SpeedChoice:
    """The paper's speed decision for a flight of ``distance_m`` leaving at ``depart_s``."""
    vb = fm.base_m_s
    total_s = fm.leg_time_s(distance_m, vb)  # pad to pad, at base speed
    lead_s = fm.before_s(vb)  # take-off to the start of the cruise phases
    payloads = state.payloads_kg
    battery = state.battery_pct
    floor = fm.reserve_pct - 1e-9

    def reaches(phases: tuple[SpeedPhase, ...]) -> bool:
        used = fm.consumption(payloads, phases, depart_s, degradations)
        return all(b - u >= floor for b, u in zip(battery, used, strict=True))

    def switch_text(sw: float | None) -> str:
        return f" from {mission_clock(depart_s + lead_s + sw)}" if sw else ""

    def slower(switch: float | None, why: Callable[[str], str]) -> SpeedChoice:
        for sw in (switch, None) if switch else (None,):
            for v in reversed(fm.speeds_m_s):
                if v < vb:
                    ph = phases_for(distance_m, v, sw, vb)
                    if reaches(ph):
                        action = f"slow to {kmh(v)}{switch_text(sw)}"
                        return SpeedChoice(Decision.SLOW_DOWN, why(action), ph)
        v = fm.speeds_m_s[0]
        action = f"slow to {kmh(v)} (the slowest: no speed keeps every landing reserve)"
        return SpeedChoice(Decision.SLOW_DOWN, why(action), phases_for(distance_m, v))

    def faster(switch: float | None) -> tuple[float, tuple[SpeedPhase, ...]] | None:
        for v in reversed(fm.speeds_m_s):
            if v > vb:
                ph = phases_for(distance_m, v, switch, vb)
                if reaches(ph):
                    return v, ph
        return None

    base = phases_for(distance_m, vb)
    failing = [
        (i, d)
        for i, d in enumerate(degradations)
        # a failure that begins once the braking has started cannot be flown differently (its
        # energy is still in the feasibility checks)
        if d is not None and d.onset_s - depart_s < lead_s + distance_m / vb
    ]
    if not failing:
        if reaches(base):
            return SpeedChoice(
                Decision.MAINTAIN,
                f"maintain {kmh(vb)}: no failure is predicted on this flight",
                base,
            )
        return slower(
            None,
            lambda a: (
                f"{a}: no failure is predicted, but at {kmh(vb)} a drone would not reach "
                "the node with its landing reserve"
            ),
        )

    sev: list[DroneSeverity] = [
        drone_severity(
            i + 1,
            fm.profile,
            payloads[i],
            vb,
            distance_m,
            battery[i],
            # severity is over the cruise distance: the failure time from the cruise start
            max(0.0, d.onset_s - depart_s - lead_s),
            d.multiplier,
        )
        for i, d in failing
    ]
    worst = max(range(len(sev)), key=lambda j: (sev[j].dls, -j))
    ft = max(0.0, failing[worst][1].onset_s - depart_s)  # from take-off
    if len(sev) == 1:
        score, what = sev[0].dls, "DLS"
    else:
        score, what = sls(sev), "SLS"
    level = severity_level(score)
    interval = min(2, int(3.0 * ft / total_s)) if total_s > 0 else 0
    cell = DECISION_TABLE[(interval, level)]
    rule = {
        Cell.SLOW_DOWN: "slow" if interval == 0 else "slow_high",
        Cell.SPEED_UP: "up",
        Cell.GREY_UP: "grey_up",
        Cell.GREY_SLOW: "grey_slow",
    }[cell]

    def why(action: str, extra: str = "") -> str:
        text = failing_reason(
            action, sev[worst].drone_id, failing[worst][1].onset_s, depart_s, lead_s, what,
            score, level.value, interval, rule, len(sev),
        )  # fmt: skip
        return text + extra

    # the phases are timed from the start of the cruise: switch at the failure time
    switch = ft - lead_s if ft - lead_s > 0.0 else None
    if cell is Cell.SLOW_DOWN:
        return slower(switch, why)
    if cell in (Cell.SPEED_UP, Cell.GREY_UP):
        up = faster(switch)
        if up is not None:
            return SpeedChoice(
                Decision.SPEED_UP, why(f"speed up to {kmh(up[0])}{switch_text(switch)}"), up[1]
            )
    if reaches(base):
        extra = "; no faster speed reaches the node" if cell is not Cell.GREY_SLOW else ""
        return SpeedChoice(Decision.MAINTAIN, why(f"maintain {kmh(vb)}", extra), base)
    return slower(switch, lambda a: why(a, f"; at {kmh(vb)} a drone would not reach the node"))


class HeuristicComposer:
    """The speed heuristic with the next-node rule; ``lookahead`` k flies up to k+1 hops."""

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        lookahead: int = 0,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        name: str | None = None,
        flight: FlightPhases | None = DEFAULT_PHASES,
    ) -> None:
        if lookahead < 0:
            raise ValueError(f"lookahead must be >= 0, got {lookahead}")
        self.fm = FlightModel(net, profile, speeds_kmh, reserve_pct, flight)
        self.lookahead = lookahead
        self.name = name or ("heuristic" if lookahead == 0 else f"lookahead{lookahead}")

    def speed(
        self,
        state: MissionState,
        distance_m: float,
        depart_s: float,
        degradations: Sequence[Degradation | None],
    ) -> SpeedChoice:
        """The speed decision for one flight (subclasses change the policy)."""
        return heuristic_speed(self.fm, state, distance_m, depart_s, degradations)

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        """The cheapest candidate flight by travel + node time + estimate to the destination."""
        if state.at_destination:
            raise CompositionError("the swarm is already at its destination")
        fm = self.fm
        dest = state.request.destination_node
        payloads = state.payloads_kg
        degr = degradations_from_forecasts(state, predictions)
        kappa = fm.profile.battery_capacity_j / fm.profile.charger_power_w / 100.0
        e_min = fm.min_pct_per_m(payloads)
        scored = []
        for w, (path, dist) in self._candidates(state).items():
            est = fm.remaining_estimate_s(w, dest, payloads)
            node_lb = 0.0 if w == dest else dist * e_min * kappa
            bound = dist / fm.max_m_s + fm.overhead_min_s + node_lb + est
            scored.append((bound, len(path), path, dist, est))
        scored.sort()
        best: tuple[tuple[bool, float, int, tuple[int, ...]], Leg] | None = None
        for bound, _, path, dist, est in scored:
            if best is not None and not best[0][0] and bound >= best[0][1]:
                break  # no remaining candidate can beat the best feasible one
            choice = self.speed(state, dist, state.time_s, degr)
            leg = fm.build_leg(
                state, path, dist, choice.phases, degr, choice.decision, choice.reason
            )
            key = (not leg.feasible, leg.travel_s + leg.expected_node_s + est, len(path), path)
            if best is None or key < best[0]:
                best = (key, leg)
        if best is None:
            raise CompositionError(f"node {state.node_id} has no neighbours")
        return fm.with_wait_if_early(state, best[1], degr)

    def _candidates(self, state: MissionState) -> dict[int, tuple[tuple[int, ...], float]]:
        """Shortest nonstop path (<= lookahead + 1 hops, avoiding visited nodes) to each node.

        The speed decision depends only on the flight's distance, so for each end node only its
        shortest candidate path matters.
        """
        u = state.node_id
        dest = state.request.destination_node
        visited = set(state.visited)
        reach = self.fm.max_range_m(state.payloads_kg, min(state.battery_pct))
        hops = self.lookahead + 1
        out: dict[int, tuple[tuple[int, ...], float]] = {}
        stack: list[tuple[tuple[int, ...], float]] = [((u,), 0.0)]
        while stack:
            path, dist = stack.pop()
            for w in self.fm.neighbours(path[-1]):
                if w in visited or w in path:
                    continue
                d = dist + self.fm.segment_m(path[-1], w)
                if len(path) > 1 and d > reach:
                    continue  # multi-hop flights only while a healthy swarm could make it
                p = (*path, w)
                old = out.get(w)
                if old is None or (d, len(p), p) < (old[1], len(old[0]), old[0]):
                    out[w] = (p, d)
                if w != dest and len(p) - 1 < hops:
                    stack.append((p, d))
        if not out:  # dead end: allow revisiting, one hop
            for w in self.fm.neighbours(u):
                out[w] = ((u, w), self.fm.segment_m(u, w))
        return out
