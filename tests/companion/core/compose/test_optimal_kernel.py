"""The optimal composer's expansion kernel (issue 16, the sixth attempt): the fused flight
options, the charging makespan and the memo of rows that cannot depend on the take-off time
give the same floats, bit for bit, as the evaluation they replace."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from companion.core.compose import OptimalComposer
from companion.core.compose.optimal_expand import Expansion, Memo, _fcfs_makespan
from companion.core.compose.optimal_flights import FlightKernel
from companion.core.energy import PAPER_PROFILE as P
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import default_network
from tests.companion.core.compose.flights_reference import fcfs_reference, flight_options

FloatArray = npt.NDArray[np.float64]
Blocks = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def _same(a: npt.NDArray[np.generic], b: npt.NDArray[np.generic]) -> bool:
    """Same shape, dtype and bytes (so -0.0 != 0.0 and every rounding counts)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _setup(comp: OptimalComposer, payloads: tuple[float, ...]) -> tuple[FloatArray, Blocks]:
    rates = np.array(
        [[consumption_pct_per_s(P, float(v), p) for p in payloads] for v in comp._speeds]
    )
    return rates, comp._phase_blocks(payloads)


@pytest.mark.parametrize("nd", [1, 2, 3, 5])
def test_fused_flight_options_are_the_per_family_floats(nd: int) -> None:
    comp = OptimalComposer(default_network(), P)
    rng = np.random.default_rng(nd)
    payloads = tuple(float(x) for x in rng.uniform(0.2, 1.5, nd))
    rates, blocks = _setup(comp, payloads)
    speeds, b = comp._speeds, comp._base_ix
    lead_s = float(blocks[0][b])
    for trial in range(40):
        km1 = np.zeros(nd) if trial % 5 == 0 else rng.uniform(0.0, 1.5, nd)
        # onsets from long past to far ahead, some straddling the flights, some never
        f: FloatArray = rng.choice([-300.0, 0.0, 5.0, 60.0, 200.0, 900.0, math.inf], nd)
        f = np.where(rng.random(nd) < 0.5, f, rng.uniform(-100.0, 1500.0, nd))
        switches = sorted({float(x) - lead_s for x in f if lead_s < x < math.inf})
        dw = np.concatenate([rng.uniform(10.0, 30_000.0, 30), [1.0, 50.0, 400.0]])
        kernel = FlightKernel(speeds, b, rates, km1, blocks)
        want = flight_options(speeds, b, dw, f[None, None, :], switches, rates, km1, blocks)
        got = kernel.options(dw, f, switches)
        assert _same(got[0], want[0]) and _same(np.moveaxis(got[1], 0, -1), want[1])
        # per option onsets (the destination's row, delayed by its wait for the window)
        n_opt = want[0].shape[1]
        delay = np.asarray(rng.uniform(0.0, 400.0, size=n_opt), dtype=np.float64)
        f_opt = f[None, :] - delay[:, None]
        want = flight_options(speeds, b, dw[:1], f_opt[None], switches, rates, km1, blocks)
        got = kernel.options(dw[:1], f_opt, switches)
        assert _same(got[0], want[0]) and _same(np.moveaxis(got[1], 0, -1), want[1])


def test_charging_makespan_is_the_fcfs_loop() -> None:
    rng = np.random.default_rng(5)
    for nd in (2, 3, 5):
        ct = rng.uniform(0.0, 3000.0, (12, 14, nd))
        ct[0, 0] = ct[0, 0, 0]  # ties between drones
        pads = rng.integers(1, nd, 12)
        ct[1] = np.where(rng.random((14, nd)) < 0.5, 100.0, ct[1])  # equal free times
        got = _fcfs_makespan(np.ascontiguousarray(np.moveaxis(ct, -1, 0)), pads)
        assert _same(got, fcfs_reference(ct, pads, 6))


def _expansion(
    comp: OptimalComposer,
    payloads: tuple[float, ...],
    onset: FloatArray,
    km1: FloatArray,
    dst: int,
    memo: Memo,
) -> Expansion:
    rates, blocks = _setup(comp, payloads)
    t = comp._t
    reach = comp.fm.max_range_m(payloads, 100.0)
    key = (payloads, tuple(km1.tolist()), tuple(np.isfinite(onset).tolist()), True)
    return Expansion(
        t.dist, t.adj, t.pads, comp._speeds, comp._base_ix, rates, km1, onset, blocks, True,
        comp.fm.reserve_pct - 1e-9, 1e-6, P.battery_capacity_j / P.charger_power_w / 100.0,
        500.0, dst, lambda u: comp._within(u, reach), memo, key,
    )  # fmt: skip


@pytest.mark.parametrize("nd", [1, 3])
def test_memoised_rows_are_the_fresh_evaluation(nd: int) -> None:
    comp = OptimalComposer(default_network(), P)
    rng = np.random.default_rng(10 + nd)
    payloads = tuple(float(x) for x in rng.uniform(0.3, 1.0, nd))
    onset = np.where(rng.random(nd) < 0.7, rng.uniform(300.0, 900.0, nd), math.inf)
    km1 = np.where(np.isfinite(onset), rng.uniform(0.2, 1.0, nd), 0.0)
    memo: Memo = {}
    n = len(comp._t.ids)
    hits = 0
    for dst in (0, n - 1):
        memo_kernel = _expansion(comp, payloads, onset, km1, dst, memo)
        fresh_kernel = _expansion(comp, payloads, onset, km1, dst, {})
        full = np.full(nd, 100.0)
        # take-offs before, around and after the onsets, each node several times
        for t_dep in np.sort(rng.uniform(0.0, 1200.0, 25)):
            for u in rng.choice(n, 6, replace=False).tolist():
                cand = memo_kernel.within(int(u))
                cand = cand[rng.random(cand.size) < 0.8]
                if cand.size == 0:
                    continue
                passed = tuple(bool(x <= t_dep) for x in onset[np.isfinite(onset)])
                table = memo_kernel.tables.get((int(u), passed))
                done_before = 0 if table is None else int(table[3].sum())
                got = memo_kernel.rows(int(u), float(t_dep), full, cand)
                want = fresh_kernel.expand(int(u), float(t_dep), full, cand)
                hits += done_before
                for g, w in zip(got[:3], want[:3], strict=True):
                    assert _same(np.asarray(g), np.asarray(w))
                # a memoised row is a constant-speed option, so the families agree on it
                fam_g = [got[3][o // len(comp._speeds)] for o in got[0].tolist()]
                fam_w = [want[3][o // len(comp._speeds)] for o in want[0].tolist()]
                assert fam_g == fam_w
    assert hits > 0
