"""results.json blocks from a nested run: pooled over outer folds, mean ± std over seeds and
over folds, per fault type, and what the inner CV selected in each fold."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT, LABEL_LOWER
from companion.predict.predictor import History, concat
from tools.experiments.nested.select import OuterFold
from tools.experiments.nested.wcfl_nested import WcflFold

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _r(v: Any) -> float:
    return round(float(v), 4)


def _mae(pred: FloatArray, h: History, j: int, rows: BoolArray | None = None) -> float:
    ex = h.kind[:, j] == LABEL_EXACT
    if rows is not None:
        ex &= rows
    return float(np.mean(np.abs(pred[ex, j] - h.y[ex, j]))) if ex.any() else float("nan")


def _spread(per_seed: Sequence[float], per_fold: Sequence[float], name: str) -> dict[str, Any]:
    s = np.array(per_seed, dtype=float)
    f = np.array(per_fold, dtype=float)
    f = f[np.isfinite(f)]
    return {
        f"{name}_mae_s": _r(s.mean()),
        f"{name}_mae_std_s": _r(s.std()),
        f"{name}_mae_per_seed": [_r(v) for v in s],
        f"{name}_mae_fold_mean_s": _r(f.mean()) if f.size else float("nan"),
        f"{name}_mae_fold_std_s": _r(f.std()) if f.size else float("nan"),
    }


def _faults(tests: Sequence[Sequence[Any]]) -> FloatArray:
    return np.concatenate(
        [np.concatenate([np.full(f.t_s.size, f.fault, dtype=object) for f in te]) for te in tests]
    )


def metric_block(
    preds: Sequence[dict[int, FloatArray]],
    hs: Sequence[History],
    seeds: Sequence[int],
    rows: Sequence[BoolArray] | None = None,
) -> dict[str, Any]:
    """Pooled TTF / uptime MAE: mean ± std over seeds, and over folds (fold MAE, seed mean)."""
    pooled = concat(list(hs))
    mask = np.concatenate(list(rows)) if rows is not None else None
    out: dict[str, Any] = {}
    for j, name in enumerate(("ttf", "uptime")):
        per_seed = [_mae(np.vstack([p[s] for p in preds]), pooled, j, mask) for s in seeds]
        per_fold = [
            float(np.mean([_mae(p[s], h, j, None if rows is None else rows[i]) for s in seeds]))
            for i, (p, h) in enumerate(zip(preds, hs, strict=True))
        ]
        out.update(_spread(per_seed, per_fold, name))
    ex = pooled.kind[:, 0] == LABEL_EXACT
    out["n_ttf"] = int((ex & mask).sum() if mask is not None else ex.sum())
    return out


def central_blocks(folds: Sequence[OuterFold], seeds: Sequence[int]) -> dict[str, Any]:
    """``mean_baseline``, ``linear_regression``, ``better_model``, ``per_fault`` and the per-fold
    detail of one outer scheme."""
    hs = [History.from_flights(list(f.test)) for f in folds]
    out: dict[str, Any] = {}
    for key, name in (("mean", "mean_baseline"), ("paper_lr", "linear_regression")):
        out[name] = metric_block([f.predictions[key] for f in folds], hs, seeds)
    better = metric_block([f.predictions["selected"] for f in folds], hs, seeds)
    lr = out["linear_regression"]
    gain = [
        100.0 * (1.0 - b / a)
        for b, a in zip(better["ttf_mae_per_seed"], lr["ttf_mae_per_seed"], strict=True)
    ]
    better.update(
        kind="nested-selected (see nested.per_fold[].selected)",
        selected_counts=dict(Counter(f.selection.winner for f in folds)),
        ttf_improvement_over_lr_pct=_r(np.mean(gain)),
        ttf_improvement_over_lr_pct_std=_r(np.std(gain)),
    )
    mb = out["mean_baseline"]
    better["beats_mean_baseline_both"] = bool(
        better["ttf_mae_s"] < mb["ttf_mae_s"] and better["uptime_mae_s"] < mb["uptime_mae_s"]
    )
    out["better_model"] = better
    pooled = concat(hs)
    fault = _faults([f.test for f in folds])
    per_fault: dict[str, Any] = {}
    for name in sorted(set(fault.tolist())):
        rows = fault == name
        entry: dict[str, Any] = {
            "n_flights": sum(sum(1 for x in f.test if x.fault == name) for f in folds),
            "n_rows": int((rows & (pooled.kind[:, 0] == LABEL_EXACT)).sum()),
        }
        for key, label in (("selected", "better"), ("paper_lr", "lr"), ("mean", "mean")):
            for j, out_name in enumerate(("ttf", "uptime")):
                vals = [
                    _mae(np.vstack([f.predictions[key][s] for f in folds]), pooled, j, rows)
                    for s in seeds
                ]
                if np.all(np.isfinite(vals)):
                    entry[f"{label}_{out_name}_mae_s"] = _r(np.mean(vals))
                    entry[f"{label}_{out_name}_mae_std_s"] = _r(np.std(vals))
        cens = rows & (pooled.kind[:, 0] == LABEL_LOWER)
        if cens.any():
            p = np.vstack([f.predictions["selected"][seeds[0]] for f in folds])
            entry["better_ttf_censored_violation_s"] = _r(
                np.mean(np.maximum(pooled.y[cens, 0] - p[cens, 0], 0.0))
            )
        per_fault[name] = entry
    out["per_fault"] = per_fault
    out["per_fold"] = [
        {
            "fold": f.index,
            "test_flights": [x.name for x in f.test],
            "selected": f.selection.winner,
            "inner_folds": f.selection.inner_folds,
            "inner_ttf_mae_s": {k: _r(v) for k, v in f.selection.inner_ttf_mae_s.items()},
            "inner_uptime_mae_s": {k: _r(v) for k, v in f.selection.inner_uptime_mae_s.items()},
            **{
                name: metric_block([f.predictions[key]], [h], seeds)
                for key, name in (
                    ("selected", "better_model"),
                    ("paper_lr", "linear_regression"),
                    ("mean", "mean_baseline"),
                )
            },
        }
        for f, h in zip(folds, hs, strict=True)
    ]
    return out


def wcfl_blocks(folds: Sequence[WcflFold], seeds: Sequence[int]) -> dict[str, Any]:
    """``wcfl`` (w = 2), ``ncfl``, ``weights``, ``continual_w0``, every variant, the inner-CV
    choice (``wcfl_selected``) and per-fault WCFL/NCFL, on the scored legs."""
    if not folds:
        return {}
    hs = [History.from_flights(list(f.test)) for f in folds]
    rows = [f.scored for f in folds]
    names = list(folds[0].predictions[seeds[0]])
    by_variant = {
        n: metric_block([{s: f.predictions[s][n] for s in seeds} for f in folds], hs, seeds, rows)
        for n in names
    }
    sel_preds = [{s: f.predictions[s][f.selected] for s in seeds} for f in folds]
    selected = metric_block(sel_preds, hs, seeds, rows)
    selected["per_fold"] = [f.selected for f in folds]
    selected["inner_ttf_mae_s"] = [{k: _r(v) for k, v in f.inner_ttf_mae_s.items()} for f in folds]
    out: dict[str, Any] = {
        "wcfl": {"weight": 2.0, **by_variant["w2"]},
        "ncfl": by_variant["ncfl"],
        "continual_w0": by_variant["w0"],
        "weights": {k[1:]: v for k, v in by_variant.items() if k[1:].isdigit() and k != "w0"},
        "wcfl_variants": by_variant,
        "wcfl_selected": selected,
    }
    pooled = concat(hs)
    mask = np.concatenate(rows)
    fault = _faults([f.test for f in folds])
    per_fault: dict[str, Any] = {}
    for name in sorted(set(fault.tolist())):
        r = (fault == name) & mask
        entry: dict[str, Any] = {}
        for n in names:
            vals = [
                _mae(np.vstack([f.predictions[s][n] for f in folds]), pooled, 0, r) for s in seeds
            ]
            if np.all(np.isfinite(vals)):
                entry[f"{n}_ttf_mae_s"] = _r(np.mean(vals))
                entry[f"{n}_ttf_mae_std_s"] = _r(np.std(vals))
        per_fault[name] = entry
    out["wcfl_per_fault"] = per_fault
    return out
