"""The optimal composer's expansion kernel: the best flight option to each candidate node.

Split out of :mod:`companion.core.compose.optimal` (issue 16, the sixth attempt). The arithmetic
of a fresh evaluation (:meth:`Expansion.expand`) is the composer's since issue 16, row by row
(each candidate's values do not depend on the other candidates); :meth:`Expansion.rows` adds a
memo of the rows that cannot depend on the take-off time, with the same floats.

When the rows cannot depend on the take-off time
------------------------------------------------
After the first expansion of a plan every take-off is at full battery. With ``f_j`` the
predicted onset of drone ``j`` relative to the take-off, a constant-speed flight's bites
``max(0, t1 - max(t0, f_j))`` of its three blocks (phases before the cruise, the cruise, the
phases after) are

* the whole block (``t1 - t0``) for every ``f_j <= 0`` (the onset passed: ``max(t0, f_j)`` is
  ``t0 >= 0``), whatever ``f_j``;
* exactly ``0.0`` when the flight lands by the onset, ``l_end <= f_j`` with ``l_end`` the
  landing time of the slowest option (``t1 - max(t0, f_j) <= t1 - f_j <= 0``); then the
  two-phase family that switches at that onset lies beyond the flight (``dw <= v_b * (f_j -
  lead)``, the composer's own test, sets its whole row to ``inf``), so it is chosen nowhere
  and changes no test (``argmin`` takes the first least cost, the constant family's).

So a row whose flight lands before every onset still ahead is the same floats as the row
evaluated with those onsets at ``+inf`` and the passed ones at ``-inf``: one table per node,
payloads, multipliers, rule and set of passed onsets (the composer keeps them across plans),
computed once for every node within the full-battery range. The destination's row (its wait
for the window depends on the take-off) and rows whose flight may straddle an onset are always
evaluated fresh.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from companion.core.compose.base import WAIT_MARGIN_S
from companion.core.compose.optimal_flights import FlightKernel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
Blocks = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
Rows = tuple[IntArray, FloatArray, BoolArray, list[float | None]]
"""Per candidate: the best option's index (speed ``o % nS`` of family ``o // nS``), its cost
(travel + node time; ``inf``: none feasible), whether it is a below-reserve row, and the
families' switch times (``None``: constant speed)."""

Table = tuple[IntArray, FloatArray, BoolArray, BoolArray, FloatArray, FloatArray]
"""A memoised node (:meth:`Expansion._table`)."""

EARLY_PENALTY_S = 1e6
"""Added to a plan that can only arrive before the window opens (kept as a last resort)."""

Memo = dict[tuple[object, ...], dict[tuple[int, tuple[bool, ...]], Table]]
"""The composer's memo: per payloads, multipliers, finite onsets and rule, the node tables by
(node, which onsets passed)."""

MEMO_TABLES = 20_000
"""A key's node tables are cleared beyond this many."""

MEMO_KEYS = 64
"""The memo is cleared beyond this many keys."""


class Expansion:
    """The flights of one plan's expansions (pure: data in, arrays out; no clock).

    Parameters are the plan's: network tables (``dist``, ``adj``, ``pads``), the speed set and
    the base speed's index, per speed and drone the healthy rates, the multipliers less one
    ``km1`` and onsets ``onset`` (``inf``: none), the phase blocks, whether below-reserve rows
    are allowed, the reserve and reach floor, charging seconds per %, the window start, the
    destination index, ``within(u)`` (the full-battery neighbours of ``u``, sorted) and the
    composer's ``memo`` with this plan's part of its key.
    """

    def __init__(
        self,
        dist: FloatArray,
        adj: BoolArray,
        pads: IntArray,
        speeds: FloatArray,
        base_ix: int,
        rates: FloatArray,
        km1: FloatArray,
        onset: FloatArray,
        blocks: Blocks,
        relax: bool,
        reserve_pct: float,
        reach_floor_pct: float,
        cap_over_p: float,
        window_start_s: float,
        dst: int,
        within: Callable[[int], IntArray],
        memo: Memo,
        memo_key: tuple[object, ...],
    ) -> None:
        self.dist, self.adj, self.pads = dist, adj, pads
        self.speeds, self.base_ix = speeds, base_ix
        self.rates, self.km1, self.onset, self.blocks = rates, km1, onset, blocks
        self.relax, self.reserve, self.reach_floor = relax, reserve_pct, reach_floor_pct
        self.cap_over_p, self.window_start, self.dst = cap_over_p, window_start_s, dst
        self.within = within
        if memo_key not in memo and len(memo) >= MEMO_KEYS:
            memo.clear()
        self.tables = memo.setdefault(memo_key, {})  # this plan's node tables, by passed onsets
        self.nd = len(onset)
        self.lead_s = float(blocks[0][base_ix])  # take-off to cruise start at base speed
        self.v_base = float(speeds[base_ix])
        self.any_few = int(pads.min()) < self.nd  # else every node charges the swarm at once
        self.kernel = FlightKernel(speeds, base_ix, rates, km1, blocks)
        self.full_column = np.full((self.nd, 1, 1), 100.0)
        self.finite = [j for j in range(self.nd) if math.isfinite(float(onset[j]))]
        self.onsets = [float(onset[j]) for j in self.finite]

    def column(self, battery: FloatArray) -> FloatArray:
        """``battery`` (nd,) as (nd, 1, 1), against the drone-first battery used."""
        if (battery == 100.0).all():
            return self.full_column
        return battery[:, None, None]

    def expand(self, u: int, t_dep: float, battery: FloatArray, cand: IntArray) -> Rows:
        """The best option to each candidate, evaluated fresh (the onsets relative to
        ``t_dep``)."""
        dw = self.dist[u, cand]  # (m,)
        m = cand.size
        f = self.onset - t_dep  # (nd,) failure onset relative to take-off
        lead_s = self.lead_s
        reserve, reach_floor = self.reserve, self.reach_floor
        # two-phase families switch at a predicted onset (phases timed from cruise start)
        switches = sorted({(x - t_dep) - lead_s for x in self.onsets if x - t_dep > lead_s})
        tt_all, used = self.kernel.options(dw, f, switches)
        left = self.column(battery) - used  # (nd, m, nO): drone first (FlightKernel)
        ok: BoolArray = _all_drones(left >= reserve)
        # the rule for flights below the reserve: only over one segment, only when no option
        # keeps the reserve to that node, and only if every drone still reaches it
        relax_rows: BoolArray = (
            self.adj[u, cand] & ~np.logical_or.reduce(ok, axis=1)
            if self.relax
            else np.zeros(m, dtype=bool)
        )  # (m,)
        feasible = ok
        low = ok  # (read only where a row is relaxed)
        if relax_rows.any():
            low = relax_rows[:, None] & _all_drones(left >= reach_floor)
            feasible = ok | low
        at_dst = cand == self.dst
        has_dst = bool(at_dst.any())
        dest_cost: FloatArray | None = None
        r = int(at_dst.argmax())  # (the destination's row, if has_dst)
        if has_dst:
            # the second-last node: wait so as not to arrive before the window opens; the
            # later take-off is checked against the predicted failures
            wait = np.maximum(0.0, self.window_start - t_dep - tt_all[r] + WAIT_MARGIN_S)
            _, used_w = self.kernel.options(dw[r : r + 1], f[None, :] - wait[:, None], switches)
            floor = reach_floor if relax_rows[r] else reserve
            ok_r = low[r] if relax_rows[r] else ok[r]
            ok_w = _all_drones((battery[:, None] - used_w[:, 0]) >= floor)
            dest_cost = np.where(
                ok_w, wait + tt_all[r], np.where(ok_r, tt_all[r] + EARLY_PENALTY_S, np.inf)
            )
        ct = np.maximum(0.0, 100.0 - left) * self.cap_over_p
        # FCFS batches: with as many pads as drones every drone charges at once (the loop
        # below then gives 0 + ct and the max of those, the same floats); fewer: the loop
        makespan = np.maximum.reduce(ct, axis=0)  # (exact: the order does not matter)
        if self.any_few:
            pads_c = self.pads[cand]
            few = (pads_c < self.nd).nonzero()[0]
            if few.size:
                makespan[few] = _fcfs_makespan(ct[:, few], pads_c[few])
        node_s = np.where(at_dst[:, None], 0.0, makespan) if has_dst else makespan
        cost = np.where(feasible, tt_all + node_s, np.inf)
        if dest_cost is not None:
            cost[r] = dest_cost
        best = cost.argmin(axis=1)
        best_cost = cost[np.arange(m), best]
        families: list[float | None] = [None, *switches]
        return best, best_cost, relax_rows, families

    def _table(self, u: int, passed: tuple[bool, ...]) -> Table:
        """The memo of ``u`` for the onsets ``passed`` (the others still ahead): per full-range
        neighbour, best, cost, below (filled as rows are evaluated), whether filled, the
        slowest option's landing time after take-off and the distance."""
        hit = self.tables.get((u, passed))
        if hit is not None:
            return hit
        near = self.within(u)
        m = near.size
        dw = self.dist[u, near]
        pre_t, _, post_t, _ = self.blocks
        l_end = ((pre_t[None, :] + dw[:, None] / self.speeds[None, :]) + post_t[None, :]).max(
            axis=1
        )  # as FlightKernel times the landing, option by option
        if len(self.tables) > MEMO_TABLES:
            self.tables.clear()
        table = self.tables[(u, passed)] = (
            np.zeros(m, dtype=np.int64),
            np.zeros(m),
            np.zeros(m, dtype=bool),
            np.zeros(m, dtype=bool),
            l_end,
            dw,
        )
        return table

    def rows(
        self,
        u: int,
        t_dep: float,
        battery: FloatArray,
        cand: IntArray,
        pos: IntArray | None = None,
        full: bool | None = None,
    ) -> Rows:
        """:meth:`expand`, with the rows that cannot depend on the take-off time (the module
        docstring says when: full batteries, the flight lands by every onset still ahead;
        never the destination's row) memoised per node: such a row is evaluated once, in an
        ordinary fresh evaluation, and then taken from the memo. ``cand`` must lie within
        ``within(u)`` (``pos``: its positions there, if known); ``full``: whether every
        battery is full (if known)."""
        if not (bool((battery >= 100.0).all()) if full is None else full):
            return self.expand(u, t_dep, battery, cand)
        passed = tuple([x <= t_dep for x in self.onsets])
        ahead = [x - t_dep for x in self.onsets if x > t_dep]
        e_best, e_cost, e_below, e_done, l_end, dw = self._table(u, passed)
        if pos is None:
            pos = np.searchsorted(self.within(u), cand)
        steady = cand != self.dst
        if ahead:
            steady &= l_end[pos] <= min(ahead)
            switch_m = [self.v_base * (x - self.lead_s) for x in ahead if x > self.lead_s]
            if switch_m:  # (implied by the landing test up to rounding; checked as the kernel)
                steady &= dw[pos] <= min(switch_m)
        hit = steady & e_done[pos]
        best, cost, below = e_best[pos], e_cost[pos], e_below[pos]
        if hit.all():
            return best, cost, below, [None]
        fresh = ~hit
        b, c, r, families = self.expand(u, t_dep, battery, cand[fresh])
        best[fresh], cost[fresh], below[fresh] = b, c, r
        new = steady & fresh
        if new.any():  # the same floats as the memo's own evaluation (module docstring)
            store = pos[new]
            e_best[store], e_cost[store], e_below[store] = best[new], cost[new], below[new]
            e_done[store] = True
        return best, cost, below, families


def _all_drones(x: BoolArray) -> BoolArray:
    """``np.all(x, axis=0)``: every drone (the first axis), as one ufunc reduction."""
    out: BoolArray = np.logical_and.reduce(x, axis=0)
    return out


def _fcfs_makespan(ct: FloatArray, pads: IntArray) -> FloatArray:
    """First-come-first-served charging makespan (k, nO) of the recharge times ``ct`` (nd, k,
    nO) at nodes with ``pads`` pads (k,): each drone in turn takes the pad that frees up
    first, and the makespan is the latest finish.

    Only the pads' free times matter, not which pad is taken, so they are kept sorted, one
    array per rank (``inf`` past a node's pads): a drone finishes at the least free time plus
    its recharge, which is inserted back in order (the median of neighbours and the new
    time). The sums are those of the composer's loop over pad indices (its ``argmin`` took
    the same least free time), the ranks only select among them.

    Examples
    --------
    >>> import numpy as np
    >>> ct = np.array([30.0, 20.0, 10.0])[:, None, None]  # three drones, one node and option
    >>> _fcfs_makespan(ct, np.array([2])).tolist()
    [[30.0]]
    >>> _fcfs_makespan(ct, np.array([1])).tolist()
    [[60.0]]
    """
    nd, k, n_opt = ct.shape
    q = int(pads.max())
    sub = ct.reshape(nd, k * n_opt)
    per = np.repeat(pads, n_opt)
    free = [np.where(per > p, 0.0, np.inf) for p in range(q)]  # sorted free times by rank
    span = np.zeros(k * n_opt)
    for i in range(nd):
        fin = free[0] + sub[i]
        span = np.maximum(span, fin)
        if i == nd - 1:
            break
        if q == 1:
            free[0] = fin
            continue
        new = [np.minimum(fin, free[1])]
        new.extend(np.maximum(free[p], np.minimum(fin, free[p + 1])) for p in range(1, q - 1))
        new.append(np.maximum(free[q - 1], fin))
        free = new
    return span.reshape(k, n_opt)
