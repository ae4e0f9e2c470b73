"""Fitting round 3's detectors on training flights only (docs/detection.md, round 3).

:func:`fit_phase_detector` ``(flights, *, seed=0, family="phase") -> DetectorConfig`` chooses,
**on the flights it is given only**, among the pre-registered candidates

* heads: 1 (round 2's single logistic) or, with ``family="heads"``, also 2 (one-vs-rest
  ``engine`` / ``surface`` heads of :mod:`companion.detect.heads`, each its own (c, h));
* feature set ``C`` (round 2) or ``P`` (``C`` + phase features, :mod:`.features`) and, with
  ``family="wide"`` (round 4), also ``Y`` (``P`` + level, RMS and z of the yaw error);
* the commanded-descent gate off / on; label window W in :data:`W_GRID`;
* CUSUM allowance c and threshold h from round 2's grids (per head),

by 3 inner fault-stratified folds (:func:`companion.features.folds.fault_folds` with ``seed``)
and round 2's rule (:func:`companion.detect.supervised.select_rule`: precision >= 0.90, then
max recall - 0.02 x delay; else max F1 - 0.02 x delay), then refits the chosen model on all
``flights`` keeping its (c, h). Per-flight feature traces depend on that flight alone (cached).

Examples
--------
>>> candidates("phase")[:2]
[(1, 'C', False, 2.0), (1, 'C', False, 4.0)]
>>> len(candidates("heads"))
24
>>> len(candidates("wide")), candidates("wide")[-1]
(18, (1, 'Y', True, 10.0))
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import replace

from companion.detect.core import DetectorConfig
from companion.detect.features import BASE_CHANNELS, WIDE_CHANNELS
from companion.detect.heads import HEADS, HeadsModel, gate_mask, head_of
from companion.detect.logit import LogitModel
from companion.detect.metrics import score_alarms
from companion.detect.supervised import (
    C_GRID,
    H_GRID,
    WARMUP_S,
    Crossed,
    _hints,
    _inner_splits,
    feature_trace,
    first_crossings,
    fit_model,
    select_rule,
)
from companion.features.vectors import Flight

SETS: tuple[str, ...] = ("C", "P")
W_GRID: tuple[float, ...] = (2.0, 4.0, 10.0)
GATES: tuple[bool, ...] = (False, True)
FAMILIES: dict[str, tuple[int, ...]] = {"phase": (1,), "heads": (1, 2), "wide": (1,)}
"""Family -> numbers of heads among the candidates (round 3 runs 1 and 2, round 4)."""
EXTRA_SETS: dict[str, tuple[str, ...]] = {"wide": ("Y",)}
"""Family -> feature sets added after :data:`SETS` (round 4's ``wide`` adds ``Y``)."""

Cand = tuple[int, str, bool, float]
"""(heads, feature set, gate, W s)."""
Params = tuple[tuple[float, float], ...]
"""Per head (allowance c, threshold h)."""

_NEVER: Crossed = {(c, h): None for c in C_GRID for h in H_GRID}
_CH = list(itertools.product(C_GRID, H_GRID))


def candidates(family: str) -> list[Cand]:
    """The pre-registered candidates of ``family`` in tie order (heads, set, gate, W)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown round-3 family {family!r} (one of {', '.join(FAMILIES)})")
    sets = (*SETS, *EXTRA_SETS.get(family, ()))
    return [(nh, fs, g, w) for nh in FAMILIES[family] for fs in sets for g in GATES for w in W_GRID]


def _fit_heads(flights: Sequence[Flight], fs: str, w: float, nh: int) -> list[LogitModel | None]:
    if nh == 1:
        m = fit_model(flights, fs, w)
        return [m if isinstance(m, LogitModel) else None]
    out: list[LogitModel | None] = []
    for name in HEADS:
        m = fit_model(flights, fs, w, positive=_is_head(name))
        out.append(m if isinstance(m, LogitModel) else None)
    return out


def _is_head(name: str) -> Callable[[Flight], bool]:
    def pos(f: Flight) -> bool:
        return head_of(f.fault) == name

    return pos


def _first(crosses: Sequence[Crossed], params: Params) -> float | None:
    times = [cr[p] for cr, p in zip(crosses, params, strict=True)]
    got = [t for t in times if t is not None]
    return min(got) if got else None


def _param_grid(nh: int) -> list[Params]:
    return [tuple(p) for p in itertools.product(_CH, repeat=nh)]


def fit_phase_detector(
    flights: Sequence[Flight], *, seed: int = 0, family: str = "phase"
) -> DetectorConfig:
    """Choose and fit round 3's detector on these (training) flights only (module doc)."""
    cands = candidates(family)
    got: dict[Cand, list[tuple[float | None, list[Crossed]]]] = {c: [] for c in cands}
    for tr, va in _inner_splits(flights, seed):
        for nh, fs, w in sorted({(c[0], c[1], c[3]) for c in cands}):
            models = _fit_heads(tr, fs, w, nh)
            for f in va:
                trace = feature_trace(f)
                mask = gate_mask(trace.x) if trace.t_s.size else None
                los = [
                    None if m is None or not trace.t_s.size else m.log_odds_rows(trace.x)
                    for m in models
                ]
                for g in GATES:
                    if (nh, fs, g, w) not in got:
                        continue
                    crosses = [
                        _NEVER
                        if lo is None
                        else first_crossings(trace.t_s, lo, mask if g else None)
                        for lo in los
                    ]
                    got[(nh, fs, g, w)].append((f.onset_s, crosses))
    keys: list[tuple[Cand, Params]] = []
    rows: list[tuple[float, float, float, float]] = []
    for cand in cands:
        pooled = got[cand]
        for params in _param_grid(cand[0]):
            sc = score_alarms([(o, _first(cr, params)) for o, cr in pooled])
            keys.append((cand, params))
            rows.append((sc.recall, sc.precision, sc.f1, sc.delay_mean_s))
    # ties go to the later row: larger total h, then larger total c, then the earlier candidate
    order = sorted(
        range(len(keys)),
        key=lambda i: (
            sum(p[1] for p in keys[i][1]),
            sum(p[0] for p in keys[i][1]),
            -cands.index(keys[i][0]),
        ),
    )
    best = order[select_rule([rows[i] for i in order])]
    (nh, fs, g, w), params = keys[best]
    return build_config(flights, nh, fs, g, w, params)


def build_config(
    flights: Sequence[Flight], nh: int, fs: str, gate: bool, w: float, params: Params
) -> DetectorConfig:
    """Refit candidate ``(nh, fs, gate, w)`` on ``flights`` with per-head ``params`` (c, h)."""
    models = _fit_heads(flights, fs, w, nh)
    chans = WIDE_CHANNELS if fs == "Y" else BASE_CHANNELS  # rounds 2-3 configs unchanged
    cfg = DetectorConfig(channels=chans, warmup_s=WARMUP_S)
    if nh == 1:
        m = models[0]
        if m is None:
            return DetectorConfig()
        m = replace(m, allowance=params[0][0], threshold=params[0][1], gate=gate)
        cfg = replace(cfg, model=m)
        return replace(cfg, hints=_hints(flights, m))
    heads = [
        (name, replace(m, allowance=c, threshold=h))
        for name, m, (c, h) in zip(HEADS, models, params, strict=True)
        if m is not None
    ]
    if not heads:
        return DetectorConfig()
    hm = HeadsModel(
        tuple(m for _, m in heads),
        tuple(n for n, _ in heads),
        gate=gate,
        label_window_s=w,
        feature_set=fs,
    )
    return replace(cfg, model=hm)
