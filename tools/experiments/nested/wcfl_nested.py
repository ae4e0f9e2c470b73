"""NCFL / WCFL variants on the nested outer folds, with the variant also chosen by inner CV.

Declared variants (all share one NCFL pre-training per fold and seed; ``--protocol legs``,
the companion's case): ``ncfl``; ``w0`` (the continual rounds with the new history ignored, a
control); ``w1`` .. ``w5`` (WCFL with weight w; w = 2 is the paper's setting and the
companion's); three ideas that could let the current flight's history help:
``w2_recency`` (only the most recently flown sortie counts w times, the mission's earlier
sorties join the old history), ``w2_local`` (the drone's own, personalised local model after
the node rounds instead of the FedAvg global one) and ``gated_w2`` / ``gated_ncfl`` (the
detection signal: time to failure 0 from the shared online detector's first alarm on).

Each fixed variant is scored on the outer test flights (a comparison of settings fixed in
advance); ``selected`` is the variant the inner CV (the same inner folds as the central models,
seed ``SELECT_SEED``) picks on the outer training flights, scored once on the outer test.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT
from companion.features.vectors import Flight
from companion.predict.predictor import History
from companion.predict.wcfl import WcflConfig, ncfl_result, pretrain, scored_mask, simulate_wcfl
from tools.experiments.nested.folds import Split, inner_splits
from tools.experiments.nested.gating import Detector, gate

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

WEIGHTS: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)


def variants(*, gated: bool) -> list[str]:
    """Declared variant names, in declared order (ties go to the earlier)."""
    names = ["ncfl", "w0", *(f"w{w:g}" for w in WEIGHTS), "w2_recency", "w2_local"]
    return names + (["gated_ncfl", "gated_w2"] if gated else [])


def run_variants(
    train: Sequence[Flight],
    test: Sequence[Flight],
    cfg: WcflConfig,
    names: Sequence[str],
    detector: Detector | None = None,
) -> tuple[dict[str, FloatArray], BoolArray]:
    """Predictions of every variant in ``names`` on the rows of ``test`` (name order) and the
    scored mask (legs after the first)."""
    te = sorted(test, key=lambda f: f.name)
    pre = pretrain(list(train), cfg)
    nc = ncfl_result(pre, te, cfg)
    out: dict[str, FloatArray] = {"ncfl": nc.predictions}
    need_w = {n for n in names if n.startswith("w") and n[1:].replace(".", "").isdigit()}
    if "w2_local" in names or "gated_w2" in names:
        need_w.add("w2")
    for name in sorted(need_w):
        res = simulate_wcfl(pre, te, weight=float(name[1:]), cfg=cfg)
        out[name] = res.predictions
        if name == "w2" and res.local_predictions is not None:
            out["w2_local"] = res.local_predictions
    if "w2_recency" in names:
        out["w2_recency"] = simulate_wcfl(pre, te, weight=2.0, cfg=cfg, recency=True).predictions
    if any(n.startswith("gated_") for n in names):
        if detector is None:
            raise ValueError("gated variants need a detector")
        dcfg = detector.fit(list(train), seed=cfg.seed)
        alarms = [detector.alarm(f, dcfg) for f in te]
        for n in names:
            if n.startswith("gated_"):
                out[n] = gate(out[n.removeprefix("gated_")], te, alarms)
    return {n: out[n] for n in names}, scored_mask(te, cfg.nodes, cfg.protocol)


@dataclass(frozen=True)
class WcflFold:
    """One outer fold: the inner choice, its inner scores, the outer predictions per seed."""

    scheme: str
    index: int
    test: tuple[Flight, ...]
    selected: str
    inner_ttf_mae_s: dict[str, float]
    scored: BoolArray
    predictions: dict[int, dict[str, FloatArray]]


def _scored_mae(pred: FloatArray, h: History, scored: BoolArray) -> tuple[float, int]:
    ex = (h.kind[:, 0] == LABEL_EXACT) & scored
    return float(np.abs(pred[ex, 0] - h.y[ex, 0]).sum()), int(ex.sum())


def nested_wcfl(
    splits: Sequence[Split],
    scheme: str,
    cfg_of: Callable[[int], WcflConfig],
    names: Sequence[str],
    *,
    seeds: Sequence[int],
    select_seed: int,
    inner_k: int,
    detector: Detector | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[WcflFold]:
    """Every variant on every outer fold and seed, plus the inner-CV choice per fold."""
    out: list[WcflFold] = []
    for i, (tr, te) in enumerate(splits):
        sums = dict.fromkeys(names, 0.0)
        count = 0
        for itr, iva in inner_splits(tr, inner_k):
            preds, sc = run_variants(itr, iva, cfg_of(select_seed), names, detector)
            h = History.from_flights(sorted(iva, key=lambda f: f.name))
            count += _scored_mae(preds[names[0]], h, sc)[1]
            for n in names:
                sums[n] += _scored_mae(preds[n], h, sc)[0]
        sums = {n: v / max(count, 1) for n, v in sums.items()}
        best = min(sums.values())
        selected = next(n for n in names if sums[n] <= best + 1e-9)
        per_seed: dict[int, dict[str, FloatArray]] = {}
        scored: BoolArray = np.zeros(0, dtype=bool)
        for seed in seeds:
            per_seed[seed], scored = run_variants(tr, te, cfg_of(seed), names, detector)
        out.append(
            WcflFold(
                scheme,
                i + 1,
                tuple(sorted(te, key=lambda f: f.name)),
                selected,
                sums,
                scored,
                per_seed,
            )
        )
        if progress is not None:
            progress(f"WCFL {scheme} fold {i + 1}/{len(splits)}: inner CV chose {selected}")
    return out
