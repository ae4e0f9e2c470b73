"""The optimal composer's flight options, all at once (nodes x options x drones, numpy).

Split out of :mod:`companion.core.compose.optimal` (issue 16). The arithmetic is
:func:`~companion.core.compose.base.phases_consumption_pct` with a leg's phases, row by row, so
a row's values do not depend on the other rows.

One form for every family (the sixth attempt)
---------------------------------------------
A flight has four blocks: the phases before the cruise ``[0, A)``, the cruise at base speed up
to the switch ``[A, S)``, the cruise at speed ``v`` ``[S, C)`` and the phases after it ``[C,
L)``, with ``S = A + J``, ``C = S + T2``, ``L = C + B``. A two-phase family switching ``J``
seconds into the cruise has ``A`` the base speed's phases, ``T2 = max(dw - v_b J, 0) / v``; the
constant speeds are the same form with ``J = 0`` and ``A`` the speed's own phases. Every extra
term of the constant speeds is then an exact zero: ``A + 0.0 == A``, ``dw - 0.0 == dw``, the
empty block's bite ``max(0, A - max(A, f))`` is ``0.0`` and ``x + r_b * 0.0 == x`` for the
non-negative shares and rates. So the constant speeds' values are the same floats as the
composer's separate evaluation of each family (kept as the test's reference,
``tests/companion/core/compose/flights_reference.py``) while the families take one numpy call
per step instead of one per family; the travel time is the landing time ``L``, the same sums.

Examples
--------
>>> import numpy as np
>>> speeds = np.array([10.0, 20.0])
>>> rates = np.array([[0.1], [0.3]])                      # % per s, one drone
>>> blocks = (np.array([5.0, 5.0]), np.array([[1.0], [1.0]]),
...           np.array([4.0, 4.0]), np.array([[0.5], [0.5]]))
>>> k = FlightKernel(speeds, 0, rates, np.array([1.0]), blocks)   # multiplier 2 after onset
>>> travel, used = k.options(np.array([200.0]), np.array([np.inf]), [])
>>> travel.tolist(), used[0].tolist()                     # healthy: no onset
([[29.0, 19.0]], [[3.5, 4.5]])
>>> travel, used = k.options(np.array([200.0]), np.array([0.0]), [])
>>> used[0].tolist()                                      # degraded from the take-off on
[[7.0, 9.0]]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def block_rate(pct: FloatArray, dur_s: FloatArray) -> FloatArray:
    """Battery share per second of a block (0 for an empty block).

    Examples
    --------
    >>> import numpy as np
    >>> block_rate(np.array([2.0, 3.0]), np.array([4.0, 0.0])).tolist()
    [0.5, 0.0]
    """
    out: FloatArray = np.where(dur_s > 0.0, pct / np.where(dur_s > 0.0, dur_s, 1.0), 0.0)
    return out


class FlightKernel:
    """Pad-to-pad travel times and battery used of every flight option, for one plan's speed
    set, rates (nS, nd), multipliers less one ``km1`` (nd,) and phase blocks
    (:meth:`OptimalComposer._phase_blocks`); the per-plan constants are computed once.

    The battery used is laid out drone first, (nd, m, nO): the reductions over the drones
    (every drone keeps the reserve, the longest recharge) are then element-wise over nd
    slabs, where numpy's reduction over a short last axis costs tens of microseconds."""

    def __init__(
        self,
        speeds: FloatArray,
        base_ix: int,
        rates: FloatArray,
        km1: FloatArray,
        blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    ) -> None:
        ns, nd = rates.shape
        pre_t, pre_p, post_t, post_p = blocks
        b = base_ix
        a_b = float(pre_t[b])
        self.ns, self.nd = ns, nd
        self.v_base = float(speeds[b])
        self.degraded = bool(np.any(km1 != 0.0))  # else every km1 term adds 0.0: left out
        self.km1_4 = km1[:, None, None, None]
        fam = nd + 1  # at most one switch family per drone
        self.speeds3 = speeds[None, None, :]
        self.post_t3 = post_t[None, None, :]
        self.rates4 = rates.T[:, None, None, :]  # (nd, 1, 1, nS)
        self.post_p4 = post_p.T[:, None, None, :]
        self.rb, self.rb3, self.rb4 = (
            rates[b],
            rates[b][:, None, None],
            rates[b][:, None, None, None],
        )
        # per family (constant speeds first, then the switches) and speed: the first block
        a = np.empty((fam, ns))
        a[0], a[1:] = pre_t, a_b
        p = np.empty((nd, fam, ns))
        p[:, 0], p[:, 1:] = pre_p.T, pre_p[b][:, None, None]
        r1 = np.empty((nd, fam, ns))
        r1[:, 0] = block_rate(pre_p, pre_t[:, None]).T
        r1[:, 1:] = block_rate(pre_p[b], np.asarray(a_b))[:, None, None]
        self.a, self.p, self.r1 = a, p, r1
        self.rate_post4 = block_rate(post_p, post_t[:, None]).T[:, None, None, :]

    def options(
        self, dw: FloatArray, f: FloatArray, switches: Sequence[float]
    ) -> tuple[FloatArray, FloatArray]:
        """Travel times (m, nO) and battery used (nd, m, nO) to the distances ``dw`` (m,);
        option ``o`` is speed ``o % nS`` of family ``o // nS`` (constant speed, then one per
        switch time of ``switches``, seconds into the cruise at base speed). ``f``: the
        failure onsets relative to the take-off, (nd,) or per option (nO, nd). A family
        whose switch lies beyond the flight (``dw <= v_b * switch``) is ``inf``."""
        m = dw.size
        nf = 1 + len(switches)
        ns, nd = self.ns, self.nd
        j = np.array([0.0, *switches])  # (nF,) seconds at base speed in the cruise
        d1 = self.v_base * j
        t2 = np.maximum(dw[:, None] - d1[None, :], 0.0)[:, :, None] / self.speeds3  # (m, nF, nS)
        a = self.a[:nf]
        s_end = a + j[:, None]  # (nF, nS)
        c_end = s_end[None] + t2
        l_end = c_end + self.post_t3
        pj = self.p[:, :nf] + self.rb3 * j[None, :, None]  # (nd, nF, nS)
        used = (pj[:, None] + self.rates4 * t2[None]) + self.post_p4  # (nd, m, nF, nS)
        if self.degraded:
            fo = f[:, None, None, None] if f.ndim == 1 else f.T.reshape(nd, 1, nf, ns)
            b1 = np.maximum(0.0, a - np.maximum(0.0, fo))  # (nd, 1, nF, nS)
            b2 = np.maximum(0.0, s_end - np.maximum(a, fo))
            b3 = np.maximum(0.0, c_end - np.maximum(s_end, fo))  # (nd, m, nF, nS)
            b4 = np.maximum(0.0, l_end - np.maximum(c_end, fo))
            extra = ((self.r1[:, None, :nf] * b1 + self.rb4 * b2) + self.rates4 * b3) + (
                self.rate_post4 * b4
            )
            used = used + self.km1_4 * extra
        if nf > 1:  # the switch lies beyond the flight: same as constant base, left out
            used[:, :, 1:][:, dw[:, None] <= d1[None, 1:]] = np.inf
        return l_end.reshape(m, nf * ns), used.reshape(nd, m, nf * ns)
