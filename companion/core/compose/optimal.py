"""Beyond the paper: an optimal composer by label-setting (A*) over recharge stops.

Model
-----
Every stop recharges fully, so the state at a stop is just *(node, mission time of take-off)*.
From a stop ``u`` left at ``t`` the swarm may fly nonstop to any node ``w`` within range along
the shortest path (overflying the nodes between), with one of these speed profiles from the
discrete set ``S`` (:data:`~companion.core.compose.base.SPEEDS_KMH`):

* a constant speed ``v ∈ S``;
* base speed until the predicted failure onset of a failing drone, then ``v ∈ S`` (the profile
  the paper's heuristic flies), one such family per drone whose failure is still ahead.

A flight is feasible when every drone keeps the landing reserve under the predicted degradations
(``Degradation`` onsets and multipliers; the battery only decreases, so checking the landing
battery checks every hop). Its cost is the pad-to-pad travel time (take-off, climb and
acceleration, the cruise, braking, descent and landing: one set per flight, which is what
skipping a stop saves) + node time at ``w`` (full-recharge makespan with pad batches; 0 at the
destination).

The search is A* on the take-off time with the admissible, consistent bound of
:meth:`~companion.core.compose.base.FlightModel.remaining_lb_s` (distance at top speed, the
charging beyond one battery, the least phase time of each leg that implies). Leaving a stop
earlier never hurts: travel times do not depend on the take-off time, and a later take-off only
lets a predicted failure bite longer, so
earliest-take-off labels dominate and label-setting is exact for this model.

Flights below the landing reserve
---------------------------------
The heuristic and exhaustive fly a leg predicted to land below the reserve when no speed keeps
it (their 70 km/h fallback, flagged infeasible), and exhaustive keeps a route with such legs when
none of its top-100 routes keeps the reserve everywhere. So that the option set contains every
leg exhaustive can fly in every state, the search also has *below-reserve* options, under the
same rule as the heuristic's fallback: a flight over **one segment** ``u-w``, only when **no
option** (no speed, no profile, no nonstop path) from this state keeps the reserve to ``w``, and
only if every drone is still predicted to reach ``w`` (landing battery >= ``REACH_FLOOR_PCT``).
Such a flight costs the same (travel + the longer recharge it implies). ``below_reserve`` says
when they are used:

* ``"earlier"`` (default): in the same search; a plan with them is kept only when it delivers
  strictly earlier than every plan keeping the reserve (ties: fewer such flights). The option set
  then contains every leg of exhaustive (a stop at every node, the heuristic's profiles and its
  below-reserve fallback), so under the same predictions its expected delivery is never later
  than exhaustive's (exhaustive's fallback is the slowest speed: any reserve-keeping option to
  the same node lands no later and with more battery, so earliest labels still dominate; with
  several drones a faster reserve-keeping flight could leave another drone emptier, which is
  the only gap in that argument).
* ``"late"``: only when no plan keeps the reserve, or the best one misses the window's end (a
  second search).
* ``"never"``: the reserve always (the old behaviour); nothing feasible -> the heuristic's
  best-effort leg.

All candidate flights of one expansion are evaluated at once with numpy (drones × nodes ×
options; :class:`~companion.core.compose.optimal_expand.Expansion`). The composer re-plans at
every call; it returns the first flight of the plan and the remaining stops as
:attr:`Leg.planned_route`.

At scale (issue 16): one exact search and a documented tie rule
----------------------------------------------------------------
``tie_rule="first"`` (the default) returns the plan of one exact search; ``tie_rule="legacy"``
the plan the composer returned before issue 16 (two passes, below), slower.

**The search** (pass 1 of both rules) is an A* on a much stronger admissible, consistent bound
``h`` (:mod:`~companion.core.compose.optimal_bounds`: the phases' energy of every leg, the fewest
legs the range allows on this network, the predicted degradation of a drone whose onset has
passed), with three changes that keep it exact:

* *window floor*: no plan delivers before the window opens (the last flight waits for it, or,
  when waiting is infeasible, pays :data:`EARLY_PENALTY_S`), so ``h' = max(h, start - label)`` is
  admissible, and consistent (``start - label`` falls by exactly the cost of a flight). Entries
  are popped by ``(max(label + h, start), h, table index)``: equal keys go to the node nearer the
  destination, so a plan that can wait for the window is found by a dive of a few expansions,
  and the search stops as soon as the destination is labelled within ``2 * WAIT_MARGIN_S`` of
  the window start (nothing can be earlier);
* *label-correcting*: with the floor, keys tie and a pop no longer proves a label, so a node
  whose label improves after its expansion is expanded again. When the destination is popped
  every remaining entry's key is at least its label; any earlier plan would have a node in the
  heap with a key no later than that plan's delivery (admissibility and consistency, and the
  dominance of earlier take-offs that the label-setting argument above already uses), so the
  label is the optimum;
* *incumbent pruning*: a relaxation (or, before any flight is evaluated, a candidate whose
  cheapest conceivable flight, :meth:`OptimalComposer._leg_lb`) with label + bound above the
  destination's label + :data:`CAP_MARGIN_S` is left out: it cannot be on an earlier plan. Within
  an expansion the destination's row is evaluated first so that its label prunes the others.

* *dead after the onsets* (issue 16, the tail): a node left after every predicted onset from
  which no chain of flights reaches the destination gets an infinite bound and is never
  relaxed (:meth:`OptimalComposer._dead_after_onsets`: after the last onset each drone uses its
  multiplier times its healthy share of every block, so no flight is longer than the degraded
  :func:`longest_leg_m`; :func:`fewest_legs` over it leaves those nodes unreached). Such a node
  is on no plan, and it is the final parent of no node that is on one (a node it could reach
  later would give it a plan), so the labels, pops and parents of every node on a plan are
  unchanged: the plans are the same (tested against the search without it). It matters when
  nothing is feasible: the search used to label every node reachable before the failure bites.

* *loss bound* (issue 16, the fifth attempt; ``loss_bound_s = δ > 0``, pass 1 of
  ``tie_rule="first"`` only; legacy's pass 2 is exact whatever pass 1's value, and δ = 0 runs
  the exact code path, the same floats): with ``L`` the destination's current label (the
  incumbent, lexicographic with its count of below-reserve flights), (a) a relaxation is left
  out when label + bound > ``cap(L)`` = ``L - δ`` (+ :data:`CAP_MARGIN_S`), raised to the window's
  end while ``L`` is late, and ``L`` itself (+ slack) while the incumbent has a below-reserve
  flight (:func:`_incumbent_cap`); (b) before a pop, the search stops with the incumbent when it
  has no below-reserve flight, ``L <= k + δ`` with ``k`` the least key in the heap, and not
  (``L`` > window end and ``k`` <= window end) (:func:`_stop_within`). *Claim*: the returned plan
  delivers at most δ later than the exact optimum ``C*``, is on time when an on-time plan
  exists, and has a below-reserve flight only if no plan keeping the reserve delivers earlier.
  *Proof*. Let ``P`` be a plan with delivery ``d < L_final - δ``. ``L`` only decreases, so at
  every moment ``d < L - δ``, and every cap is at least ``L - δ`` (the late and risky caps are
  higher); each node of ``P`` has label + bound <= ``d`` (admissibility, and the dominance of
  earlier take-offs), so none of ``P``'s relaxations was left out, and, as in the exactness
  argument above, while ``P`` is not found some node of it is in the heap with key <= ``d``.
  Stopping by (b) at ``L <= k + δ`` then gives ``L - δ <= k <= d``, contradicting
  ``d < L - δ``: no such ``P`` exists, so ``L <= C* + δ``.
  The other ends of the search are the exact ones (the destination popped: every key >= its
  ``L``; the window stop: ``L`` within the margin of the window start, below which nothing
  delivers), where ``L <= C* + δ`` holds the same way for the pruned plans. On time: while
  ``L`` is late the cap is at least the window end, so no on-time plan is left out, and (b) does
  not stop while some key (a lower bound on those plans) is on time. Reserve: (b) never stops
  with a risky incumbent, and while the incumbent is risky the cap is the exact one; a plan
  pruned earlier under a reserve-keeping incumbent ``L'`` delivers after ``L' - δ``, and every
  later incumbent entered below that cap, so it is no later than those plans. The bound is per
  plan: a mission re-plans, so its delivery under unchanged predictions is within δ per
  re-plan of the optimum at the first call (a suffix of a plan is a plan at its next stop), and
  under the true failures it can differ either way.

So the planned delivery (``last_arrival_s``) and the feasibility rules (reserve, below-reserve
flights only when strictly earlier, ties to fewer of them) are those of the legacy search; only
the choice among equally early plans differs (ties within the 1e-9 s tolerance of the label
comparisons included). Tested in every state of the 400 recorded requests
(``tests/companion/core/compose/test_optimal_scale.py``: same planned delivery to 1e-6 s, same
feasibility of the first leg); docs/composition.md "At scale" counts the requests whose legs
differ and the experiment's outcomes before and after.

**Legacy** (pass 2): the original search (same heap keys, arithmetic and tie rules), dropping
every relaxation whose label + strong bound exceeds ``cap = max(C, window start + 2 margins) +
1e-6`` with ``C`` pass 1's value. Why it returns the original plan: every node of the original
plan has label + strong bound <= its delivery <= cap (admissibility), so none of its relaxations
is dropped; a node whose final label exceeds the cap is never labelled in pass 2, and by
consistency it is not the final parent of any node below the cap; the labels below the cap are
relaxed in the same order with the same values, so the pops of those nodes, their parents and
the termination are the same. Candidates that are settled, or whose cheapest conceivable flight
cannot beat or tie their label or exceeds the cap, are left out before the flights of an
expansion are evaluated: their rows would not change anything (each row's arithmetic is
independent of the others). What is not covered is a relaxation within 1e-9 s of a tie
threshold; the equivalence test (recorded legs of 400 seeded requests) checks it in practice.

Per expansion (both rules, the same floats): the bounds are memoised per destination, payloads
and multipliers, the reachable sets per node and range; the charging makespan of a node with at
least as many pads as drones is the longest recharge (what the FCFS loop gives then); a swarm
with no predicted degradation skips the degradation terms (they add 0.0). Sixth attempt
(docs/composition.md): a row whose flight cannot depend on the take-off time (full batteries,
landing by every onset still ahead, or every onset passed) is memoised per node
(:mod:`~companion.core.compose.optimal_expand`); the flight families share one fused kernel
(:class:`~companion.core.compose.optimal_flights.FlightKernel`); the bound is tabled by the count
of onsets passed (:func:`~companion.core.compose.optimal_bounds.bound_levels`); each the same
floats as before (tested byte for byte against the previous evaluation).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.compose.base import (
    SPEEDS_KMH,
    WAIT_MARGIN_S,
    CompositionError,
    Decision,
    Degradation,
    Leg,
    MissionState,
    SpeedPhase,
    degradations_from_forecasts,
    phases_for,
)
from companion.core.compose.heuristic import HeuristicComposer
from companion.core.compose.optimal_bounds import (
    SHRINK,
    bound_levels,
    fewest_legs,
    longest_leg_m,
    remaining_lb_s,
)
from companion.core.compose.optimal_expand import EARLY_PENALTY_S as EARLY_PENALTY_S  # re-export
from companion.core.compose.optimal_expand import Expansion, Memo
from companion.core.compose.optimal_tables import net_tables
from companion.core.compose.wording import mission_clock
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases, after_cruise, before_cruise
from companion.core.forecast import FailureForecast
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import SkywayNetwork

FloatArray = npt.NDArray[np.float64]

TIE_RULES = ("first", "legacy")
"""Which of several equally early plans the optimal returns (see the module docstring)."""

BELOW_RESERVE_RULES = ("never", "late", "earlier")
"""When the optimal may plan flights below the reserve (see the module docstring)."""

CAP_MARGIN_S = 1e-6
"""Slack of the search's cap over the optimum's value (float rounding of the labels)."""

DEFAULT_LOSS_BOUND_S = 0.0
"""Default loss bound of the search: 0, the exact optimum. The bounded search (a plan at most
``loss_bound_s`` later than the optimum; 5 s was chosen a priori) was measured not to shorten
the tail (docs/composition.md "Fifth attempt"), so it is an option, not the default."""

REACH_FLOOR_PCT = 1e-6
"""Least predicted landing battery of a flight below the reserve (it must still reach)."""


def _incumbent_cap(
    incumbent_s: float, risky: int, loss_bound_s: float, window_end_s: float
) -> float:
    """The cap on label + bound once the destination is labelled ``incumbent_s`` with ``risky``
    flights below the reserve: the incumbent (+ float slack) when exact (``loss_bound_s`` 0)
    or when the incumbent is risky; else ``loss_bound_s`` below it, never below the window's
    end while the incumbent is late (an on-time plan is never left out for a late one).

    Examples
    --------
    >>> _incumbent_cap(100.0, 0, 0.0, 50.0) == 100.0 + CAP_MARGIN_S
    True
    >>> _incumbent_cap(100.0, 0, 5.0, 500.0) == 95.0 + CAP_MARGIN_S
    True
    >>> _incumbent_cap(100.0, 0, 5.0, 98.0) == 98.0 + CAP_MARGIN_S
    True
    >>> _incumbent_cap(100.0, 1, 5.0, 500.0) == 100.0 + CAP_MARGIN_S
    True
    """
    if loss_bound_s <= 0.0 or risky > 0:
        return incumbent_s + CAP_MARGIN_S
    lowered = incumbent_s - loss_bound_s
    if incumbent_s > window_end_s:  # late: keep every plan that could be on time
        lowered = max(lowered, window_end_s)
    return lowered + CAP_MARGIN_S


def _stop_within(
    incumbent_s: float, risky: int, min_open_key_s: float, loss_bound_s: float, window_end_s: float
) -> bool:
    """True when the search may stop with its incumbent: one with no flight below the reserve
    that delivers within ``loss_bound_s`` of the least open key (a lower bound on every plan
    not yet found), and not late while some open key is on time.

    Examples
    --------
    >>> _stop_within(104.0, 0, 100.0, 5.0, 500.0)
    True
    >>> _stop_within(106.0, 0, 100.0, 5.0, 500.0)
    False
    >>> _stop_within(104.0, 1, 100.0, 5.0, 500.0)  # a risky incumbent: search on
    False
    >>> _stop_within(104.0, 0, 100.0, 5.0, 102.0)  # late, and an on-time plan may exist
    False
    >>> _stop_within(math.inf, 0, 100.0, 5.0, 500.0)  # no incumbent
    False
    >>> _stop_within(math.inf, 0, math.inf, 5.0, 500.0)
    False
    """
    if risky > 0 or not math.isfinite(incumbent_s):
        return False  # (a risky incumbent: the exact rule, the destination's pop, decides)
    if incumbent_s > min_open_key_s + loss_bound_s:
        return False
    return incumbent_s <= window_end_s or min_open_key_s > window_end_s


@dataclass(frozen=True)
class _Option:
    speed_ix: int
    switch_s: float | None  # None: constant speed
    below_reserve: bool = False  # a reaching flight below the landing reserve (see the rule)


Parent = tuple[int, int, bool, list[float | None]]
"""A node's parent in the search: the node, the option index, below the reserve, the option
families of that expansion (:class:`~companion.core.compose.optimal_expand.Expansion`)."""


class OptimalComposer:
    """Exact earliest-delivery composer over stops, speeds and nonstop multi-hop flights.

    ``below_reserve``: when flights below the landing reserve are planned
    (:data:`BELOW_RESERVE_RULES`). ``tie_rule``: which of several equally early plans is
    flown (:data:`TIE_RULES`: ``"first"``, that of the one exact search; ``"legacy"``, the plan
    of the composer before issue 16, slower). ``loss_bound_s``: with ``tie_rule="first"``, a
    plan may deliver up to this much later than the optimum (proof in the module docstring;
    0, the default, is the exact search; ``ValueError`` if negative or not finite).
    """

    def __init__(
        self,
        net: SkywayNetwork,
        profile: DroneProfile,
        speeds_kmh: Sequence[float] = SPEEDS_KMH,
        reserve_pct: float = LANDING_RESERVE_PCT,
        below_reserve: str = "earlier",
        flight: FlightPhases | None = DEFAULT_PHASES,
        tie_rule: str = "first",
        loss_bound_s: float = DEFAULT_LOSS_BOUND_S,
    ) -> None:
        if below_reserve not in BELOW_RESERVE_RULES:
            raise ValueError(f"below_reserve must be one of {BELOW_RESERVE_RULES}")
        if tie_rule not in TIE_RULES:
            raise ValueError(f"tie_rule must be one of {TIE_RULES}")
        if not (math.isfinite(loss_bound_s) and loss_bound_s >= 0.0):
            raise ValueError(f"loss_bound_s must be a finite number >= 0, got {loss_bound_s}")
        self.loss_bound_s = float(loss_bound_s)
        self.below_reserve = below_reserve
        self.tie_rule = tie_rule
        self._fallback = HeuristicComposer(net, profile, 0, speeds_kmh, reserve_pct, flight=flight)
        self.fm = self._fallback.fm
        self.name = "optimal"
        self.last_arrival_s = math.inf
        """Planned delivery of the last :meth:`plan` (inf without a plan)."""
        self._t = net_tables(net)
        self._speeds = np.array(self.fm.speeds_m_s)
        self._base_ix = int(np.argmin(np.abs(self._speeds - self.fm.base_m_s)))
        self._legs: dict[tuple[int, float], FloatArray] = {}
        self._bounds: dict[
            tuple[int, tuple[float, ...], bool, tuple[float, ...]],
            tuple[FloatArray, FloatArray, FloatArray],
        ] = {}
        self._near: dict[tuple[int, float], npt.NDArray[np.int64]] = {}
        self._rows: Memo = {}  # Expansion's memo of node tables
        self._swarms: dict[
            tuple[float, ...],
            tuple[FloatArray, tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
        ] = {}
        self._lbs: dict[
            tuple[int, float, tuple[float, ...], int],
            tuple[npt.NDArray[np.int64], FloatArray, int],
        ] = {}

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        """The first flight of an earliest-delivery plan under the predictions."""
        if state.at_destination:
            raise CompositionError("the swarm is already at its destination")
        degr = degradations_from_forecasts(state, predictions)
        plan = self.plan(state, degr, relax=self.below_reserve == "earlier")
        if self.below_reserve == "late" and (
            plan is None or self.last_arrival_s > state.request.window.end_s
        ):
            safe, safe_s = plan, self.last_arrival_s
            plan = self.plan(state, degr, relax=True)
            if safe is not None and not self.last_arrival_s < safe_s - 1e-9:
                plan = safe
        if plan is None:  # nothing feasible under the predictions: best effort
            leg = self._fallback.next_leg(state, predictions)
            return leg
        (w, opt), rest = plan[0], tuple(p[0] for p in plan[1:])
        return self._leg(state, w, opt, degr, rest)

    def plan(
        self,
        state: MissionState,
        degradations: Sequence[Degradation | None],
        relax: bool = True,
    ) -> list[tuple[int, _Option]] | None:
        """The stops (node id, flight option) of an optimal plan, or None if none is feasible."""
        t = self._t
        fm = self.fm
        profile = fm.profile
        payloads = state.payloads_kg
        nd = len(payloads)
        speeds = self._speeds
        rates, blocks = self._swarm(payloads)
        window_start = state.request.window.start_s
        window_end = state.request.window.end_s
        delta = self.loss_bound_s
        onset = np.array([math.inf if d is None else d.onset_s for d in degradations])
        km1 = np.array([0.0 if d is None else d.multiplier - 1.0 for d in degradations])
        src = t.index[state.node_id]
        dst = t.index[state.request.destination_node]
        if not math.isfinite(float(t.dist[src, dst])):
            return None  # (the old bound is inf exactly there)
        reserve = fm.reserve_pct - 1e-9
        reach_floor = REACH_FLOOR_PCT
        cap_over_p = profile.battery_capacity_j / profile.charger_power_w / 100.0
        range_full = fm.max_range_m(payloads, 100.0)
        bounds = self._strong_bounds(dst, payloads, relax, km1, rates, blocks)
        # after every predicted onset: the nodes from which no chain of degraded flights
        # reaches the destination (the bound is infinite there; see the module docstring)
        dead = self._dead_after_onsets(dst, relax, km1, onset, rates, blocks)
        levels, level_h = bound_levels(bounds[0], bounds[1], onset, dead)
        healthy_h = level_h[0]

        def h_new(idx: npt.NDArray[np.int64], take_off_s: FloatArray) -> FloatArray:
            """Lower bound on the time still needed from nodes ``idx`` left at ``take_off_s``
            (:func:`bound_levels`: the drones' bounds by the onsets passed at the take-off)."""
            if not levels.size:  # no onset predicted: one level
                out: FloatArray = healthy_h[idx]
            else:
                out = level_h[levels.searchsorted(take_off_s, side="right"), idx]
            return out

        lb = self._leg_lb(payloads, blocks, rates)
        lb_key = (payloads, dst)
        full_battery = np.full(nd, 100.0)
        n = len(t.ids)
        n_speeds = len(speeds)
        finite_onset = np.isfinite(onset)
        kernel = Expansion(
            t.dist, t.adj, t.pads, speeds, self._base_ix, rates, km1, onset, blocks, relax,
            reserve, reach_floor, cap_over_p, window_start, dst,
            lambda u: self._within(u, range_full), self._rows,
            (payloads, tuple(km1.tolist()), tuple(finite_onset.tolist()), relax),
        )  # fmt: skip

        def search(
            key: FloatArray | None, cap_s: float, value_only: bool
        ) -> tuple[FloatArray, npt.NDArray[np.bool_], dict[int, Parent]]:
            """Label-setting from the source, popping by label + ``key``; a relaxation whose
            label + ``h_new`` exceeds ``cap_s`` is dropped (``value_only``: the cap follows the
            destination's label, for the optimum's value alone)."""
            label = np.full(n, math.inf)
            label[src] = state.time_s
            risky = np.zeros(n, dtype=np.int64)  # flights below the reserve on the way
            parent: dict[int, Parent] = {}
            settled = np.zeros(n, dtype=bool)
            h_src = h_new(np.array([src]), np.array([state.time_s]))[0] if key is None else key[src]
            # pass 1 pops by max(label + bound, window start) (no plan delivers before the
            # window opens), ties to the smaller bound (the deeper node), then the table index,
            # and re-opens a node whose label improves after its expansion (label-correcting:
            # the floor makes keys tie, so a pop no longer proves a label); the old search pops
            # by label + key, then the index, label-setting
            correcting = key is None
            floor = window_start if correcting else -math.inf
            version = [0] * n  # a heap entry is stale once its node relabels
            any_risky = False  # a label with a flight below the reserve
            bounded = correcting and delta > 0.0
            heap = [(max(state.time_s + h_src, floor), 0.0, src, 0)]
            first = True
            cap = cap_s

            def relax_from(
                u: int,
                t_dep: float,
                battery: FloatArray,
                cand: npt.NDArray[np.int64],
                pos: npt.NDArray[np.int64],
                full: bool,
            ) -> bool:
                """Evaluate the flights from ``u`` to ``cand`` (at ``pos`` in its neighbours)
                and relax their nodes; True when a plan delivers as the window opens (the
                search is over)."""
                nonlocal cap, any_risky
                best, c_arr, below_rows, families = kernel.rows(u, t_dep, battery, cand, pos, full)
                tws = t_dep + c_arr
                hv_arr = h_new(cand, tws)
                f_arr = tws + hv_arr
                # the rows that relax their node (each node is one row: independent tests, in
                # row order; the cap can only fall within the loop, so it is checked again).
                # Finite label and bound and label + bound <= cap: with a finite cap the sum's
                # test implies the other two (t_dep is finite)
                keep = f_arr <= cap if cap < math.inf else np.isfinite(f_arr)
                old_arr = label[cand]
                better = tws < old_arr - 1e-9
                if any_risky or below_rows.any():  # (else no count of risky flights differs)
                    nr_arr = risky[u] + below_rows.astype(np.int64)
                    better |= (tws <= old_arr + 1e-9) & (nr_arr < risky[cand])
                rows_k = (keep & better).nonzero()[0]
                if rows_k.size == 0:
                    return False
                r_u = int(risky[u])
                for tw, hv, w, o, below in zip(
                    tws[rows_k].tolist(),
                    hv_arr[rows_k].tolist(),
                    cand[rows_k].tolist(),
                    best[rows_k].tolist(),
                    below_rows[rows_k].tolist(),
                    strict=True,
                ):
                    if tw + hv > cap:
                        continue
                    nr = r_u + below
                    label[w] = tw
                    risky[w] = nr
                    any_risky = any_risky or nr > 0
                    parent[w] = (u, o, below, families)
                    kv = hv if key is None else float(key[w])
                    tie = kv if key is None else 0.0
                    version[w] += 1
                    settled[w] = False  # (correcting: expand again with the better label)
                    heapq.heappush(heap, (max(tw + kv, floor), tie, w, version[w]))
                    if w == dst and value_only:
                        cap = min(cap, _incumbent_cap(tw, nr, delta, window_end))
                    if w == dst and tw <= window_start + 2.0 * WAIT_MARGIN_S:
                        settled[dst] = True  # delivers when the window opens: none earlier
                        heap.clear()
                        return True
                return False

            while heap:
                if bounded and _stop_within(
                    float(label[dst]), int(risky[dst]), heap[0][0], delta, window_end
                ):
                    settled[dst] = True  # within the loss bound of the optimum (docstring)
                    break
                _, _, u, ver = heapq.heappop(heap)
                if settled[u] or (correcting and ver != version[u]):
                    continue
                settled[u] = True
                if u == dst:
                    break
                t_dep = float(label[u])
                if first:  # the swarm's batteries now; every later take-off is fully charged
                    battery = np.array(state.battery_pct)
                    full = bool((battery >= 100.0).all())
                    near = self._within(u, fm.max_range_m(payloads, float(battery.min())))
                    lb_near = lb(t.dist[u, near], near == dst)
                    at_dst = (near == dst).nonzero()[0]
                    dpos = int(at_dst[0]) if at_dst.size else -1
                    first = False
                else:
                    battery, full = full_battery, True
                    near, lb_near, dpos = self._lb_near(u, range_full, lb, lb_key)
                # left out before the flights are evaluated: a candidate whose cheapest
                # conceivable flight cannot beat (or tie) its label, or exceeds the cap (row by
                # row, so the same rows and floats as over the candidates alone; a finite
                # bound is implied by the cap's test when the cap is finite)
                tw_lb = t_dep + lb_near
                h_lb = h_new(near, tw_lb)
                ok = tw_lb <= label[near] + 1e-9
                ok &= tw_lb + h_lb <= cap if cap < math.inf else np.isfinite(h_lb)
                if not correcting:
                    ok &= ~settled[near]
                pos = ok.nonzero()[0]
                if pos.size == 0:
                    continue
                cand = near[pos]
                if key is None and pos.size > 1 and dpos >= 0 and ok[dpos]:
                    # the destination first: its label is an incumbent that leaves out the
                    # other candidates it beats (they would only be popped after it)
                    at = pos == dpos
                    if relax_from(u, t_dep, battery, cand[at], pos[at], full):
                        break
                    pos = pos[~at]
                    cand = near[pos]
                    tw_lb = t_dep + lb_near[pos]
                    keep = tw_lb + h_new(cand, tw_lb) <= cap
                    pos, cand = pos[keep], cand[keep]
                    if cand.size == 0:
                        continue
                if relax_from(u, t_dep, battery, cand, pos, full):
                    break
            return label, settled, parent

        # 1. the optimum's value, fast (A* on the strong bound, pruned by the incumbent)
        value, reached, first_parent = search(None, math.inf, value_only=True)
        if not reached[dst]:
            self.last_arrival_s = math.inf
            return None
        if self.tie_rule == "first":  # its plan (the documented tie rule)
            label, settled, parent = value, reached, first_parent
        else:
            h = self._lower_bounds(dst, payloads, 0.0 if relax else fm.reserve_pct)
            # 2. the plan the search used to return: the same pops (by label + the old bound),
            # leaving out every node that cannot be on a plan delivering by the cap (see docs)
            cap_s = max(float(value[dst]), window_start + 2.0 * WAIT_MARGIN_S) + CAP_MARGIN_S
            label, settled, parent = search(h, cap_s, value_only=False)
        self.last_arrival_s = float(label[dst])
        if not settled[dst]:
            return None
        out: list[tuple[int, _Option]] = []
        node = dst
        while node != src:
            u, o, below, families = parent[node]
            out.append((t.ids[node], _Option(o % n_speeds, families[o // n_speeds], below)))
            node = u
        out.reverse()
        return out

    def _strong_bounds(
        self,
        dst: int,
        payloads: tuple[float, ...],
        relax: bool,
        km1: FloatArray,
        rates: FloatArray,
        blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per node and drone (n, nd): :func:`remaining_lb_s` healthy and degraded (from the
        drone's predicted onset on), and per node the healthy maximum over the drones;
        memoised per destination, payloads, rule and multipliers (a request re-plans with the
        same ones at most nodes; a pure function of the key)."""
        key = (dst, payloads, relax, tuple(km1.tolist()))
        hit = self._bounds.get(key)
        if hit is not None:
            return hit
        fm = self.fm
        speeds = self._speeds
        kappa = fm.profile.battery_capacity_j / fm.profile.charger_power_w / 100.0
        usable = 100.0 - (fm.reserve_pct * (not relax))
        legs = self._fewest_legs(dst, longest_leg_m(speeds, rates, blocks[1], blocks[3], usable))
        pre_t, pre_p, post_t, post_p = blocks
        dist_dst = self._t.dist[:, dst]
        out = []
        for mult in (np.ones(len(payloads)), 1.0 + km1):
            per_drone = []
            for j, k in enumerate(mult):
                one = slice(j, j + 1)
                per_drone.append(
                    remaining_lb_s(
                        dist_dst, speeds, rates[:, one] * k, pre_t, pre_p[:, one] * k, post_t,
                        post_p[:, one] * k, kappa, usable, legs,
                    )
                )  # fmt: skip
            out.append(np.stack(per_drone, axis=1))
        triple = (out[0], out[1], out[0].max(axis=1))
        if len(self._bounds) > 64:
            self._bounds.clear()
        self._bounds[key] = triple
        return triple

    def _dead_after_onsets(
        self,
        dst: int,
        relax: bool,
        km1: FloatArray,
        onset: FloatArray,
        rates: FloatArray,
        blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    ) -> npt.NDArray[np.bool_] | None:
        """Per node: True when, left after every predicted onset, no chain of flights reaches
        ``dst`` (None without a finite onset, or when every node can). After the last onset
        every drone ``j`` uses ``1 + km1[j]`` times its healthy share of every block, so no
        flight is longer than :func:`longest_leg_m` with the drones' rates scaled so; the
        breadth-first search of :func:`fewest_legs` over that length (cached per destination
        and length) leaves those nodes unreached. A pure function of its arguments."""
        bites = np.isfinite(onset)
        if not bites.any():
            return None
        mult = np.where(bites, 1.0 + km1, 1.0)
        usable = 100.0 - (self.fm.reserve_pct * (not relax))
        pre_p, post_p = blocks[1] * mult, blocks[3] * mult
        leg_m = longest_leg_m(self._speeds, rates * mult, pre_p, post_p, usable)
        dead = ~np.isfinite(self._fewest_legs(dst, leg_m))
        return dead if bool(dead.any()) else None

    def _within(self, u: int, reach_m: float) -> npt.NDArray[np.int64]:
        """The nodes a flight from ``u`` may reach: within ``reach_m`` (+1e-6) or adjacent, in
        index order (memoised per node and reach; the full-battery reach repeats)."""
        key = (u, reach_m)
        hit = self._near.get(key)
        if hit is None:
            if len(self._near) > 50_000:
                self._near.clear()
            du = self._t.dist[u]
            hit = self._near[key] = np.nonzero(
                (du > 0.0) & ((du <= reach_m + 1e-6) | self._t.adj[u])
            )[0]
        return hit

    def _lb_near(
        self,
        u: int,
        reach_m: float,
        lb: Callable[[FloatArray, npt.NDArray[np.bool_]], FloatArray],
        key: tuple[tuple[float, ...], int],
    ) -> tuple[npt.NDArray[np.int64], FloatArray, int]:
        """The nodes within ``reach_m`` of ``u`` (:meth:`_within`), ``lb`` of the flights to
        them and the destination's position among them (-1: none), memoised per node, range,
        payloads and destination ``key`` (a pure function of them; ``lb`` row by row)."""
        k = (u, reach_m, *key)
        hit = self._lbs.get(k)
        if hit is None:
            if len(self._lbs) > 50_000:
                self._lbs.clear()
            dst = key[1]
            near = self._within(u, reach_m)
            at_dst = (near == dst).nonzero()[0]
            dpos = int(at_dst[0]) if at_dst.size else -1
            hit = self._lbs[k] = (near, lb(self._t.dist[u, near], near == dst), dpos)
        return hit

    def _fewest_legs(self, dst: int, leg_m: float) -> FloatArray:
        """:func:`fewest_legs` to ``dst``, cached per composer (a request re-plans to the same
        destination with the same swarm at every node)."""
        key = (dst, leg_m)
        hit = self._legs.get(key)
        if hit is None:
            if len(self._legs) > 64:
                self._legs.clear()
            hit = self._legs[key] = fewest_legs(self._t.dist, dst, leg_m)
        return hit

    def _leg_lb(
        self,
        payloads: tuple[float, ...],
        blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
        rates: FloatArray,
    ) -> Callable[[FloatArray, npt.NDArray[np.bool_]], FloatArray]:
        """A lower bound on the cost (travel + node time) of any flight option over ``dw``
        metres, as :meth:`plan` computes it: the phases' least time, the distance at top speed
        and, at a stop, the recharge of the least energy any option uses (the longest drone's
        recharge bounds the charging makespan; failures only add energy). Scaled by
        :data:`~companion.core.compose.optimal_bounds.SHRINK` against float rounding."""
        pre_t, pre_p, post_t, post_p = blocks
        t_ph = float(pre_t.min() + post_t.min())
        e_ph = np.maximum(0.0, pre_p.min(axis=0) + post_p.min(axis=0))  # (nd,)
        e_min = (rates / self._speeds[:, None]).min(axis=0)  # (nd,) % per metre
        kappa = self.fm.profile.battery_capacity_j / self.fm.profile.charger_power_w / 100.0
        inv_top = 1.0 / float(self._speeds.max())

        def lb(dw: FloatArray, at_dst: npt.NDArray[np.bool_]) -> FloatArray:
            charge = kappa * np.max(e_ph[None, :] + dw[:, None] * e_min[None, :], axis=1)
            out: FloatArray = (dw * inv_top + t_ph + np.where(at_dst, 0.0, charge)) * SHRINK
            return out

        return lb

    def _swarm(
        self, payloads: tuple[float, ...]
    ) -> tuple[FloatArray, tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
        """Per speed and drone the healthy consumption (% per s, (nS, nd)) and
        :meth:`_phase_blocks`, memoised per payloads (a pure function of them; read-only
        arrays)."""
        hit = self._swarms.get(payloads)
        if hit is None:
            profile = self.fm.profile
            rates = np.array(
                [
                    [consumption_pct_per_s(profile, float(v), p) for p in payloads]
                    for v in self._speeds
                ]
            )  # (nS, nd)
            blocks = self._phase_blocks(payloads)
            for a in (rates, *blocks):
                a.setflags(write=False)
            if len(self._swarms) > 256:
                self._swarms.clear()
            hit = self._swarms[payloads] = (rates, blocks)
        return hit

    def _phase_blocks(
        self, payloads: tuple[float, ...]
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per speed: the phases before the cruise (duration (nS,), battery % (nS, nd)) and after
        it (same), as :func:`companion.core.compose.base.leg_blocks` has them."""
        fm = self.fm
        ns, nd = len(self._speeds), len(payloads)
        pre_t, post_t = np.zeros(ns), np.zeros(ns)
        pre_p, post_p = np.zeros((ns, nd)), np.zeros((ns, nd))
        if fm.flight is not None:
            for k, v in enumerate(fm.speeds_m_s):
                for i, p in enumerate(payloads):
                    b = before_cruise(fm.profile, p, v, fm.flight)
                    a = after_cruise(fm.profile, p, v, fm.flight)
                    pre_t[k], post_t[k] = b.duration_s, a.duration_s
                    pre_p[k, i], post_p[k, i] = b.pct(fm.profile), a.pct(fm.profile)
        return pre_t, pre_p, post_t, post_p

    def _lower_bounds(
        self, dst: int, payloads: tuple[float, ...], reserve_pct: float
    ) -> FloatArray:
        """:meth:`FlightModel.remaining_lb_s` for every node at once (consistent for A*), with
        ``reserve_pct`` the least landing battery a plan may use (0 with below-reserve flights,
        so that the bound stays admissible for them)."""
        fm = self.fm
        d = self._t.dist[:, dst]
        usable = 100.0 - reserve_pct
        need = d * fm.min_pct_per_m(payloads)
        kappa = fm.profile.battery_capacity_j / fm.profile.charger_power_w / 100.0
        with np.errstate(invalid="ignore"):
            stops = np.maximum(0.0, np.ceil(need / usable - 1e-9) - 1.0)
        out: FloatArray = d / fm.max_m_s + np.maximum(0.0, need - usable) * kappa
        out = np.where(d > 0.0, out + (stops + 1.0) * fm.overhead_min_s, 0.0)
        return np.where(np.isfinite(d), out, np.inf)

    def _path(self, a: int, b: int) -> tuple[int, ...]:
        t = self._t
        i, j = t.index[a], t.index[b]
        out = [a]
        while i != j:
            i = int(t.nxt[i, j])
            out.append(t.ids[i])
        return tuple(out)

    def _leg(
        self,
        state: MissionState,
        to: int,
        opt: _Option,
        degradations: Sequence[Degradation | None],
        rest: tuple[int, ...],
    ) -> Leg:
        fm = self.fm
        path = self._path(state.node_id, to)
        dist = float(self._t.dist[self._t.index[state.node_id], self._t.index[to]])
        v = fm.speeds_m_s[opt.speed_ix]
        phases: tuple[SpeedPhase, ...] = phases_for(dist, v, opt.switch_s, fm.base_m_s)
        how = f"{v * 3.6:.0f} km/h" + (
            f" from {opt.switch_s:.0f} s into the cruise ({fm.base_m_s * 3.6:.0f} km/h before)"
            if opt.switch_s
            else ""
        )
        then = f", then {len(rest)} more stop(s)" if rest else " (the destination)"
        reason = (
            f"fly {how}: the optimal plan flies nonstop over {len(path) - 1} segment(s) to node"
            f" {to}{then}"
        )
        if opt.below_reserve:
            reason += "; a drone lands below its landing reserve (no flight to that node keeps it)"
        leg = fm.build_leg(
            state, path, dist, phases, degradations, Decision.OPTIMAL, reason, planned_route=rest
        )
        start = state.request.window.start_s
        if opt.below_reserve and to == state.request.destination_node:
            early = start - leg.expected_arrival_s
            if early > 0.0:  # wait for the window as the plan did, if it still reaches
                waited = fm.build_leg(
                    state,
                    path,
                    dist,
                    phases,
                    degradations,
                    Decision.OPTIMAL,
                    f"{reason}; then wait {early:.0f} s before take-off so as not to arrive"
                    f" before the window opens at {mission_clock(start)}",
                    wait_before_s=early + WAIT_MARGIN_S,
                    planned_route=rest,
                )
                if min(waited.expected_battery_pct) >= REACH_FLOOR_PCT:
                    return waited
            return leg
        return fm.with_wait_if_early(state, leg, degradations)
