"""The nested run's independent work items, spread over ``--executor`` (issue 16, item 2).

One work item is one outer fold of one scheme and one *part*:

* ``central``: the inner CV among the candidates on that fold's outer training flights, then the
  winner and the references refitted once per seed and the outer test flights predicted
  (:func:`.select.nested` on that fold alone);
* ``wcfl``: the inner choice among the NCFL / WCFL variants, then every variant per WCFL seed
  (:func:`.wcfl_nested.nested_wcfl` on that fold alone).

Inner selection therefore stays inside its outer item, and no item reads another's flights
or results. Every fit seeds itself (``torch.manual_seed(seed)``, ``Predictor.create(...,
seed=)``), so an item's result depends on the context and the item only: any executor returns
the serial loop's folds (``tests/tools/nested/test_fold_work.py``). Each item sets its torch
threads first (``threads``: 1 in every worker; the command's ``--threads`` only when the run is
serial in the calling process).

Examples
--------
>>> from tools.experiments.nested.run import RunConfig
>>> ctx = NestedContext(RunConfig(wcfl=True), (("fault", ((), ())), ("day", ((),))), "t")
>>> [(w.scheme, w.index, w.part) for w in work_items(ctx)][:3]
[('fault', 0, 'central'), ('fault', 0, 'wcfl'), ('fault', 1, 'central')]
>>> len(work_items(ctx))
6
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from companion.features.vectors import Flight
from tools.executors import ExecutorSpec, map_ordered, per_process
from tools.experiments.nested.folds import Split
from tools.experiments.nested.gating import CachedDetector
from tools.experiments.nested.report import central_blocks, wcfl_blocks
from tools.experiments.nested.run import (
    RunConfig,
    candidate_set,
    detector_for,
    fit_predict_for,
    wcfl_names,
)
from tools.experiments.nested.select import OuterFold, nested
from tools.experiments.nested.wcfl_nested import WcflFold, nested_wcfl

_log = logging.getLogger("tools.experiments.prediction")
PARTS: tuple[str, ...] = ("central", "wcfl")


@dataclass(frozen=True)
class NestedContext:
    """What every work item needs: the run's settings, the outer folds of each scheme (in
    scheme order) and a token naming this run (the per-process detector cache's key)."""

    cfg: RunConfig
    schemes: tuple[tuple[str, tuple[Split, ...]], ...]
    token: str
    threads: int = 1

    def folds(self, scheme: str) -> tuple[Split, ...]:
        """The outer folds of ``scheme``."""
        return dict(self.schemes)[scheme]


@dataclass(frozen=True)
class FoldWork:
    """One work item: fold ``index`` (0-based) of ``scheme``, its ``central`` or ``wcfl`` part."""

    scheme: str
    index: int
    part: str


def work_items(ctx: NestedContext) -> list[FoldWork]:
    """Every item of the run, scheme by scheme, fold by fold (``wcfl`` only when enabled)."""
    parts = PARTS if ctx.cfg.wcfl else PARTS[:1]
    return [
        FoldWork(scheme, i, part)
        for scheme, folds in ctx.schemes
        for i in range(len(folds))
        for part in parts
    ]


def _detector(ctx: NestedContext) -> CachedDetector | None:
    return per_process("nested.detector", (ctx.cfg, ctx.token), lambda k: detector_for(k[0]))


def _flights(ctx: NestedContext) -> list[Flight]:
    seen: dict[int, Flight] = {}
    for _scheme, folds in ctx.schemes:
        for tr, te in folds:
            for f in (*tr, *te):
                seen.setdefault(id(f), f)
    return list(seen.values())


def run_item(ctx: NestedContext, item: FoldWork) -> OuterFold | WcflFold:
    """The result of one work item (a module-level function: executors pickle it by name)."""
    import torch

    torch.set_num_threads(max(1, ctx.threads))
    # the first copy of this run's context a process sees is kept: its Flight objects carry the
    # detector's per-flight caches (Ray deserialises the context anew for every task)
    ctx = per_process("nested.context", ctx.token, lambda _t: ctx)
    cfg = ctx.cfg
    folds = ctx.folds(item.scheme)
    split = folds[item.index]
    det = _detector(ctx)
    where = f"{item.scheme} fold {item.index + 1}/{len(folds)}"
    if item.part == "central":
        (of,) = nested(
            [],
            item.scheme,
            candidate_set(cfg, det),
            fit_predict_for(det),
            seeds=cfg.seeds,
            select_seed=cfg.select_seed,
            inner_k=cfg.inner_k,
            splits=[split],
            reference=cfg.reference,
        )
        _log.info("%s: selected %s", where, of.selection.winner)
        return replace(of, index=item.index + 1)
    if item.part == "wcfl":
        (wf,) = nested_wcfl(
            [split],
            item.scheme,
            cfg.wcfl_config,
            wcfl_names(cfg, det),
            seeds=cfg.wcfl_seeds,
            select_seed=cfg.select_seed,
            inner_k=cfg.inner_k,
            detector=det,
        )
        _log.info("WCFL %s: inner CV chose %s", where, wf.selected)
        return replace(wf, index=item.index + 1)
    raise ValueError(f"unknown work part {item.part!r} (central or wcfl)")


def scheme_results(
    ctx: NestedContext,
    spec: ExecutorSpec | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Every scheme's results.json blocks (as the serial loop in the tests), the work items run
    by ``spec``'s executor (default: serial, here); the same blocks whichever executor and
    however many workers."""
    items = work_items(ctx)
    det = _detector(ctx)
    cands = candidate_set(ctx.cfg, det)
    if det is not None and (ctx.cfg.wcfl or any(c.gated for c in cands)):
        det.warm(_flights(ctx))  # the serial run builds the same caches; forks inherit them
    done = map_ordered(run_item, ctx, items, spec or ExecutorSpec(), progress)
    names = [c.name for c in cands]
    out: dict[str, dict[str, Any]] = {}
    for scheme, _folds in ctx.schemes:
        mine = [r for w, r in zip(items, done, strict=True) if w.scheme == scheme]
        outer = [r for r in mine if isinstance(r, OuterFold)]
        blocks = central_blocks(outer, ctx.cfg.seeds)
        if ctx.cfg.wcfl:
            wf: Sequence[WcflFold] = [r for r in mine if isinstance(r, WcflFold)]
            blocks.update(wcfl_blocks(list(wf), ctx.cfg.wcfl_seeds))
        blocks["candidates"] = names
        blocks["detector"] = "companion.detect.offline" if det is not None else None
        out[scheme] = blocks
    return out
