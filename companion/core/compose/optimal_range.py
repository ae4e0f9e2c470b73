"""A tighter bound for the optimal composer once every predicted onset has passed (issue 16).

:func:`range_graph_bound_s` is a backward Dijkstra over the *range graph* (every pair of nodes
some flight could join) with the cheapest cost of a flight of each length. It applies from a
node left with a full battery after every predicted onset: then the optimal's options are the
constant speeds alone (no switch family) and each drone ``j`` uses ``k_j`` times its healthy
share of every block (take-off phases, cruise, landing phases), so a leg of ``d`` metres at
speed ``v`` costs exactly

    travel_v(d) + max_j k_j·used_vj(d)·κ      (at a stop; the travel alone into the destination)

when it is feasible (every drone keeps the landing reserve, or, over one segment with
below-reserve flights allowed, still reaches). The charging makespan is at least the longest
drone's recharge (pad batches only add), the wait for the window only adds, so the cheapest
feasible speed is a lower bound of every flight's cost; it is nondecreasing in ``d`` (every
term grows and the feasible speeds shrink), so taking it at ``d`` rounded down to ``step_m``
keeps it a lower bound. Shortest paths over these edge costs are then an admissible, consistent
bound (a Dijkstra distance satisfies ``h(u) <= c(u, w) + h(w)`` on every edge); feasibility is
taken with a slack of :data:`FEAS_SLACK_PCT` and the result scaled by ``SHRINK`` so that float
rounding never makes it inadmissible. It captures what the distance-based bounds miss: stops
are discrete (a leg cannot end between nodes, nor use a fraction of a stop).

Examples
--------
>>> import numpy as np
>>> dist = np.array([[0.0, 600.0, 1200.0], [600.0, 0.0, 600.0], [1200.0, 600.0, 0.0]])
>>> adj = np.array([[False, True, False], [True, False, True], [False, True, False]])
>>> blocks = (np.array([10.0]), np.array([[5.0]]), np.array([10.0]), np.array([[5.0]]))
>>> h = range_graph_bound_s(quantised(dist), adj, 2, np.array([20.0]), np.array([[1.0]]), blocks,
...                         np.array([1.0]), 1.0, 60.0, 60.0)
>>> [round(float(x), 3) for x in h]  # node 0 must stop at node 1 (1200 m would use 70 %)
[140.0, 50.0, 0.0]
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.compose.optimal_bounds import SHRINK

FloatArray = npt.NDArray[np.float64]

FEAS_SLACK_PCT = 1e-6
"""A flight counts as feasible for the bound up to this much beyond its battery limit."""


def _cost_grid(
    d_m: FloatArray,
    speeds_m_s: FloatArray,
    rates_pct_s: FloatArray,
    blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    mult: FloatArray,
    kappa_s_per_pct: float,
    usable_pct: float,
) -> tuple[FloatArray, FloatArray]:
    """Cheapest cost of a flight of each length ``d_m``: at a stop, and into the destination."""
    pre_t, pre_p, post_t, post_p = blocks
    tt = d_m[:, None] / speeds_m_s[None, :]  # (g, nS)
    used = (pre_p[None] + rates_pct_s[None] * tt[..., None] + post_p[None]) * mult  # (g, nS, nd)
    worst = used.max(axis=-1)
    travel = pre_t[None, :] + tt + post_t[None, :]
    ok = worst <= usable_pct + FEAS_SLACK_PCT
    stop = np.where(ok, travel + kappa_s_per_pct * np.maximum(0.0, worst), np.inf).min(axis=1)
    last = np.where(ok, travel, np.inf).min(axis=1)
    return stop, last


def quantised(dist_m: FloatArray, step_m: float = 1.0) -> npt.NDArray[np.int32]:
    """``dist_m`` rounded down to ``step_m`` cells (int32; unreachable and beyond 2**30 cells:
    ``2**30``), computed once per network for :func:`range_graph_bound_s`.

    Examples
    --------
    >>> import numpy as np
    >>> quantised(np.array([[0.0, 2.5], [np.inf, 1.0]])).tolist()
    [[0, 2], [1073741824, 1]]
    """
    big = float(2**30)
    with np.errstate(invalid="ignore"):
        q = np.floor(np.minimum(dist_m / step_m, big))
    return np.where(np.isfinite(q), q, big).astype(np.int32)


def range_graph_bound_s(
    cells: npt.NDArray[np.int32],
    adj: npt.NDArray[np.bool_],
    dst: int,
    speeds_m_s: FloatArray,
    rates_pct_s: FloatArray,
    blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    mult: FloatArray,
    kappa_s_per_pct: float,
    usable_pct: float,
    adjacent_usable_pct: float,
    step_m: float = 1.0,
) -> FloatArray:
    """Lower bound on the remaining time from each node, left fully charged after every onset.

    Parameters
    ----------
    cells, adj
        All-pairs network distances ``(n, n)`` (symmetric) as :func:`quantised` cells of
        ``step_m`` and the adjacency of the nodes (symmetric).
    dst
        Index of the destination.
    speeds_m_s, rates_pct_s, blocks
        The speed set ``(nS,)``, healthy consumption ``(nS, nd)`` in % per second and the phase
        blocks (durations ``(nS,)`` and battery shares ``(nS, nd)`` before and after the cruise).
    mult
        Each drone's consumption multiplier ``(nd,)`` (1 when healthy).
    kappa_s_per_pct
        Charging seconds per % of battery.
    usable_pct, adjacent_usable_pct
        Battery a flight may use; over one segment (adjacent nodes), with flights below the
        reserve allowed, the larger share.
    step_m
        The cells' length (a flight's cost is nondecreasing in its length, so the cost of its
        cell's lower end bounds it).

    Returns
    -------
    FloatArray
        Seconds per node, ``0`` at the destination, ``inf`` where no chain of flights reaches it.
    """
    n = cells.shape[0]
    pre_p, post_p = blocks[1], blocks[3]
    e_min = ((pre_p + post_p) * mult).max(axis=1)  # (nS,) the worst drone's phases' share
    per_m = ((rates_pct_s / speeds_m_s[:, None]) * mult).max(axis=1)  # (nS,)
    top = max(usable_pct, adjacent_usable_pct) + FEAS_SLACK_PCT
    longest = float(np.max(np.maximum(0.0, top - e_min) / per_m))
    g = min(int(np.floor(longest / step_m)) + 2, 2**30)
    grid = np.arange(g, dtype=float) * step_m
    inf1 = np.array([np.inf])
    tables = []
    for usable in (usable_pct, adjacent_usable_pct):
        stop, last = _cost_grid(
            grid, speeds_m_s, rates_pct_s, blocks, mult, kappa_s_per_pct, usable
        )
        tables.append((np.concatenate([stop, inf1]), np.concatenate([last, inf1])))
    (stop, last), (stop_a, last_a) = tables
    q = np.minimum(cells[dst], g)
    h_open = np.where(adj[dst], last_a[q], last[q])  # the last flight: into the destination
    pen = np.zeros(n)  # inf once a node is settled (its entry no longer changes)
    h = np.full(n, np.inf)
    h[dst], h_open[dst], pen[dst] = 0.0, np.inf, np.inf
    while True:
        w = int(np.argmin(h_open))
        hw = float(h_open[w])
        if not np.isfinite(hw):
            break
        h[w], h_open[w], pen[w] = hw, np.inf, np.inf
        q = np.minimum(cells[w], g)
        c = stop[q]
        nb = np.nonzero(adj[w])[0]
        c[nb] = stop_a[q[nb]]
        c += pen
        c += hw
        np.minimum(h_open, c, out=h_open)
    out: FloatArray = h * SHRINK
    return out
