"""The reference for :class:`companion.core.compose.optimal_flights.FlightKernel`: the optimal
composer's flight options as it evaluated them up to the fifth attempt of issue 16 (one pass per
family), verbatim, so that the test can check the fused kernel gives the same floats.

The arithmetic is
:func:`~companion.core.compose.base.phases_consumption_pct` with a leg's phases, row by row, so
a row's values do not depend on the other rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def flight_options(
    speeds: FloatArray,
    base_ix: int,
    dw: FloatArray,
    f_on: FloatArray,
    switches: Sequence[float],
    rates: FloatArray,
    km1: FloatArray,
    blocks: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[FloatArray, FloatArray]:
    """Pad-to-pad travel times (m, nO) and battery used (m, nO, nd) of every flight option.

    ``dw``: flight distances; ``f_on``: failure onsets relative to the actual take-off,
    broadcastable to (m, nO, nd); ``switches``: switch times of the two-phase families
    (base speed before), relative to the start of the cruise the phases are planned from;
    ``blocks``: :meth:`OptimalComposer._phase_blocks`;
    ``speeds``, ``base_ix``: the cruise speed set and the index of the base speed. The arithmetic is
    :func:`~companion.core.compose.base.phases_consumption_pct` with the leg's phases.
    """
    ns = len(speeds)
    nd = rates.shape[1]
    pre_t, pre_p, post_t, post_p = blocks
    f_all = np.broadcast_to(f_on, (dw.size, ns * (1 + len(switches)), nd))
    b = base_ix
    rb = rates[b]
    vb = float(speeds[b])
    degraded = bool(np.any(km1 != 0.0))  # else every km1 term adds 0.0: left out, same floats

    def bite(t0: FloatArray | float, t1: FloatArray, f: FloatArray) -> FloatArray:
        """Seconds of [t0, t1) after the onset f."""
        return np.maximum(0.0, t1 - np.maximum(t0, f))

    def block_rate(pct: FloatArray, dur: FloatArray) -> FloatArray:
        return np.where(dur > 0.0, pct / np.where(dur > 0.0, dur, 1.0), 0.0)

    if degraded:
        rate_pre = block_rate(pre_p, pre_t[:, None])[None]
        rate_post = block_rate(post_p, post_t[:, None])[None]

    # constant speed: [0, A) phases before, [A, A + tt) cruise, [A + tt, A + tt + B) after
    tt = dw[:, None] / speeds[None, :]  # (m, nS)
    fc = f_all[:, :ns, :]
    a_t = pre_t[None, :, None]
    c_end = a_t + tt[..., None]
    l_end = c_end + post_t[None, :, None]
    travel = [pre_t[None, :] + tt + post_t[None, :]]
    healthy = pre_p[None] + rates[None] * tt[..., None] + post_p[None]
    used = [
        healthy
        + km1
        * (
            rate_pre * bite(0.0, a_t, fc)
            + rates[None] * bite(a_t, c_end, fc)
            + rate_post * bite(c_end, l_end, fc)
        )
        if degraded
        else healthy
    ]
    a_b = float(pre_t[b])
    for q, j in enumerate(switches):
        fq = f_all[:, (q + 1) * ns : (q + 2) * ns, :]
        d1 = vb * j
        t2 = np.maximum(dw - d1, 0.0)[:, None] / speeds[None, :]  # (m, nS)
        s_end = a_b + j
        c_end = s_end + t2[..., None]
        l_end = c_end + post_t[None, :, None]
        c = pre_p[b] + rb * j + rates[None] * t2[..., None] + post_p[None]
        if degraded:
            c = c + km1 * (
                block_rate(pre_p[b], np.asarray(a_b)) * bite(0.0, np.asarray(a_b), fq)
                + rb * bite(a_b, np.asarray(s_end), fq)
                + rates[None] * bite(s_end, c_end, fq)
                + rate_post * bite(c_end, l_end, fq)
            )
        c[dw <= d1] = np.inf  # the switch lies beyond the flight: same as constant base
        travel.append(a_b + j + t2 + post_t[None, :])
        used.append(c)
    return np.concatenate(travel, axis=1), np.concatenate(used, axis=1)


def fcfs_reference(ct: FloatArray, pads: npt.NDArray[np.int64], max_pads: int) -> FloatArray:
    """The charging makespan loop of the optimal composer up to the fifth attempt (verbatim):
    ``ct`` (k, nO, nd) recharge times at nodes with ``pads`` (k,) pads."""
    nd = ct.shape[-1]
    pad_ix = np.arange(max_pads)
    free = np.where(pad_ix[None, None, :] < pads[:, None, None], 0.0, np.inf)
    free = np.broadcast_to(free, (*ct.shape[:2], max_pads)).copy()
    span = np.zeros(ct.shape[:2])
    for i in range(nd):
        k = np.argmin(free, axis=-1)[..., None]
        fin = np.take_along_axis(free, k, -1)[..., 0] + ct[..., i]
        np.put_along_axis(free, k, fin[..., None], -1)
        span = np.maximum(span, fin)
    return span
