"""The reference the executor tests compare against: the nested run fold after fold, scheme by
scheme, in this process (what the command did before ``--executor``; the command now runs
:func:`tools.experiments.nested.fold_work.scheme_results`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from companion.features.vectors import Flight
from tools.experiments.nested.folds import Split, outer_splits
from tools.experiments.nested.report import central_blocks, wcfl_blocks
from tools.experiments.nested.run import (
    Log,
    RunConfig,
    candidate_set,
    detector_for,
    fit_predict_for,
    wcfl_names,
)
from tools.experiments.nested.select import OuterFold, nested
from tools.experiments.nested.wcfl_nested import WcflFold, nested_wcfl


def scheme_blocks(
    flights: Sequence[Flight],
    scheme: str,
    cfg: RunConfig,
    log: Log,
    splits: Sequence[Split] | None = None,
) -> dict[str, Any]:
    """Every results.json block of one outer scheme (or of the given ``splits``), fold after
    fold in this process."""
    det = detector_for(cfg)
    cands = candidate_set(cfg, det)
    folds = list(splits) if splits is not None else outer_splits(flights, scheme, cfg.outer_k)
    outer: list[OuterFold] = nested(
        flights,
        scheme,
        cands,
        fit_predict_for(det),
        seeds=cfg.seeds,
        select_seed=cfg.select_seed,
        inner_k=cfg.inner_k,
        splits=folds,
        progress=log,
        reference=cfg.reference,
    )
    out = central_blocks(outer, cfg.seeds)
    if cfg.wcfl:
        wf: list[WcflFold] = nested_wcfl(
            folds,
            scheme,
            cfg.wcfl_config,
            wcfl_names(cfg, det),
            seeds=cfg.wcfl_seeds,
            select_seed=cfg.select_seed,
            inner_k=cfg.inner_k,
            detector=det,
            progress=log,
        )
        out.update(wcfl_blocks(wf, cfg.wcfl_seeds))
    out["candidates"] = [c.name for c in cands]
    out["detector"] = "companion.detect.offline" if det is not None else None
    return out
