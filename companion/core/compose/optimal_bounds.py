"""Lower bounds for the optimal composer's search on large networks (issue 16).

:func:`remaining_lb_s` bounds the time a fully charged swarm still needs from a node to the
destination, from the node's network distance ``D`` alone. Every leg of any plan is flown along
a shortest path between its stops, so the legs' lengths add up to at least ``D``; every leg pays
its take-off/landing phases once (time and energy); every stop before the destination recharges
what the leg used (the charging makespan is at least the longest drone's recharge); the last leg
needs no recharge; a predicted failure only adds energy. With ``k`` the fewest legs the drones'
range allows, for each drone ``j`` and every price ``λ`` in ``[0, κ]`` (``κ`` seconds per % of
recharge):

    time >= D·min_v(1/v + λ·e_j(v)) + k·(t_phases + λ·E_phases_j) - λ·U

with ``e_j(v)`` the drone's healthy battery share per metre at cruise speed ``v``, ``U`` the
usable battery (100 % minus the least landing level a plan may keep). It is the Lagrangian dual
of the linear relaxation "cover ``D`` with any mix of speeds, pay ``κ`` per % used beyond the last
leg's battery"; taking the maximum over the finitely many ``λ`` where the minimising speed
changes gives that relaxation's exact value. Each term is consistent (a leg ``u → w`` of length
``d >= D_u - D_w`` costs at least ``d·min_v(..) + t_phases + λ·E_phases_j`` and ``k`` grows by at
most one per leg), so the maximum is consistent and A* with it is label-setting.

Examples
--------
>>> import numpy as np
>>> speeds = np.array([20.0, 30.0])                     # m/s
>>> rates = np.array([[0.05], [0.09]])                  # % per s, one drone
>>> lb = remaining_lb_s(np.array([0.0, 3000.0, 30000.0]), speeds, rates,
...                     np.array([10.0, 10.0]), np.array([[3.0], [3.0]]),
...                     np.array([15.0, 15.0]), np.array([[2.0], [2.0]]), 10.0, 90.0)
>>> [round(float(x), 1) for x in lb]
[0.0, 125.0, 1075.0]
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

SHRINK = 1.0 - 1e-9
"""The bounds are scaled by this so that float rounding never makes them inadmissible."""


def remaining_lb_s(
    dist_m: FloatArray,
    speeds_m_s: FloatArray,
    rates_pct_s: FloatArray,
    pre_t_s: FloatArray,
    pre_pct: FloatArray,
    post_t_s: FloatArray,
    post_pct: FloatArray,
    kappa_s_per_pct: float,
    usable_pct: float,
    legs: FloatArray | None = None,
) -> FloatArray:
    """Admissible, consistent lower bound on the remaining time from each node (see the module).

    Parameters
    ----------
    dist_m
        Network distance of each node to the destination (``inf``: unreachable).
    speeds_m_s
        The cruise speed set, shape ``(nS,)``.
    rates_pct_s
        Healthy consumption per drone at each speed, % of battery per second, ``(nS, nd)``.
    pre_t_s, pre_pct, post_t_s, post_pct
        The take-off/climb/acceleration and braking/descent/landing phases per speed: their
        durations ``(nS,)`` and battery shares ``(nS, nd)``.
    kappa_s_per_pct
        Charging seconds per % of battery.
    usable_pct
        Battery a leg may use (100 minus the least landing level).
    legs
        Optional per node: a lower bound on the legs still to fly (for example
        :func:`fewest_legs`), consistent (at most one less after any feasible leg).

    Returns
    -------
    FloatArray
        Seconds, ``0`` at the destination, ``inf`` where unreachable or beyond every range.
    """
    d = np.asarray(dist_m, dtype=float)
    e = rates_pct_s / speeds_m_s[:, None]  # (nS, nd) % per metre
    inv_v = 1.0 / speeds_m_s  # (nS,)
    t_ph = float(pre_t_s.min() + post_t_s.min())
    e_ph = pre_pct.min(axis=0) + post_pct.min(axis=0)  # (nd,)
    reach = (usable_pct - e_ph) / e.min(axis=0)  # (nd,) longest leg of each drone
    r_min = float(reach.min())
    out = np.zeros(d.shape)
    pos = d > 0.0
    if r_min <= 0.0:
        out[pos] = np.inf
        return out
    with np.errstate(invalid="ignore"):
        k = np.maximum(1.0, np.ceil(d / r_min - 1e-9))
    if legs is not None:
        k = np.maximum(k, legs)
    best = np.zeros(d.shape)
    for j in range(e.shape[1]):
        for lam in _prices(inv_v, e[:, j], kappa_s_per_pct):
            m = float(np.min(inv_v + lam * e[:, j]))
            term = d * m + k * (t_ph + lam * float(e_ph[j])) - lam * usable_pct
            best = np.maximum(best, term)
    out = np.where(pos, best * SHRINK, 0.0)
    return np.where(np.isfinite(d), out, np.inf)


def longest_leg_m(
    speeds_m_s: FloatArray,
    rates_pct_s: FloatArray,
    pre_pct: FloatArray,
    post_pct: FloatArray,
    usable_pct: float,
) -> float:
    """No feasible leg is longer: the shortest of the drones' healthy ranges at their most
    economical speed with the phases' least energy.

    Examples
    --------
    >>> import numpy as np
    >>> longest_leg_m(np.array([20.0, 30.0]), np.array([[0.05], [0.09]]),
    ...               np.array([[3.0], [3.0]]), np.array([[2.0], [2.0]]), 90.0)
    34000.0
    """
    e = (rates_pct_s / speeds_m_s[:, None]).min(axis=0)
    e_ph = pre_pct.min(axis=0) + post_pct.min(axis=0)
    return float(((usable_pct - e_ph) / e).min())


def fewest_legs(dist_m: FloatArray, dst: int, leg_m: float) -> FloatArray:
    """Fewest legs from every node to ``dst`` when a leg joins nodes at most ``leg_m`` apart
    (breadth-first search over the all-pairs distances ``dist_m``; ``inf``: unreachable).

    Examples
    --------
    >>> import numpy as np
    >>> d = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]])
    >>> fewest_legs(d, 0, 1.5).tolist()
    [0.0, 1.0, 2.0]
    """
    n = dist_m.shape[0]
    out = np.full(n, np.inf)
    out[dst] = 0.0
    seen = np.zeros(n, dtype=bool)
    seen[dst] = True
    frontier = np.array([dst])
    level = 0.0
    limit = leg_m * (1.0 + 1e-9) + 1e-6
    while frontier.size:
        level += 1.0
        nxt = np.any(dist_m[frontier] <= limit, axis=0) & ~seen
        frontier = np.nonzero(nxt)[0]
        out[frontier] = level
        seen |= nxt
    return out


def bound_levels(
    healthy_s: FloatArray,
    degraded_s: FloatArray,
    onset_s: FloatArray,
    dead: npt.NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The bound from every node for every take-off time, as a table by *level*.

    ``healthy_s`` and ``degraded_s`` (n, nd): each drone's bound without and with its predicted
    degradation; a drone is degraded for a take-off at or after its onset ``onset_s`` (nd,;
    ``inf``: none); ``dead`` (n,): nodes with no plan after every onset (bound ``inf`` then).
    The bound of a take-off is the maximum over the drones, so it changes only at the distinct
    onsets: with ``levels`` those onsets sorted, a take-off at ``t`` has level
    ``searchsorted(levels, t, side="right")`` (how many are at or before ``t``) and the bound
    ``table[level, node]``, the same floats as the maximum taken row by row (a maximum is
    exact; at ``t = inf`` that maximum also counts the drones without an onset as degraded,
    whose two columns the composer's bounds have equal: multiplier 1).

    Examples
    --------
    >>> import numpy as np
    >>> healthy = np.array([[10.0, 12.0], [5.0, 4.0]])
    >>> degraded = np.array([[20.0, 13.0], [9.0, 6.0]])
    >>> levels, table = bound_levels(healthy, degraded, np.array([100.0, np.inf]))
    >>> levels.tolist(), table.tolist()
    ([100.0], [[12.0, 5.0], [20.0, 9.0]])
    >>> float(table[np.searchsorted(levels, 100.0, side="right"), 0])
    20.0
    """
    levels = np.unique(onset_s[np.isfinite(onset_s)])  # sorted, distinct
    rows = [healthy_s.max(axis=1)]
    for onset in levels.tolist():
        bitten = onset_s <= onset
        rows.append(np.where(bitten[None, :], degraded_s, healthy_s).max(axis=1))
    if dead is not None and levels.size:
        rows[-1] = np.where(dead, np.inf, rows[-1])
    return levels, np.stack(rows)


def _prices(inv_v: FloatArray, e: FloatArray, kappa: float) -> list[float]:
    """0, ``kappa`` and every price in between at which two speeds cost the same."""
    out = {0.0, kappa}
    n = inv_v.size
    for a in range(n):
        for b in range(a + 1, n):
            de = e[b] - e[a]
            if de != 0.0:
                lam = (inv_v[a] - inv_v[b]) / de
                if 0.0 < lam < kappa:
                    out.add(float(lam))
    return sorted(out)
