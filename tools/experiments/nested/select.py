"""Inner selection and the nested loop (pure: flights in, predictions out).

For each outer fold: the outer training flights are cut into inner folds (by flight,
:func:`.folds.inner_splits`); every candidate is fitted on each inner training part and scored
on its inner validation flights; the candidate with the lowest pooled inner time-to-failure MAE
(exact labels; ties: the earlier declared) wins. Only then is the winner refitted on the whole
outer training set, once per seed, and the outer test flights predicted. ``fit_predict`` is
only ever given flights of the outer training set during selection
(``tests/tools/nested/test_select.py`` checks this with a recording fake).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT
from companion.features.vectors import Flight
from companion.predict.predictor import History
from tools.experiments.nested.candidates import MEAN, PAPER_LR, Candidate
from tools.experiments.nested.folds import inner_splits, outer_splits

FloatArray = npt.NDArray[np.float64]
FitPredict = Callable[
    [Sequence[Candidate], Sequence[Flight], Sequence[Flight], int], dict[str, FloatArray]
]
"""``fit_predict(candidates, train_flights, target_flights, seed) -> {name: (n, 2)}``."""


@dataclass(frozen=True)
class Selection:
    """What the inner CV of one outer training set chose, and every candidate's inner score."""

    winner: str
    inner_ttf_mae_s: dict[str, float]
    inner_uptime_mae_s: dict[str, float]
    inner_folds: int


@dataclass(frozen=True)
class OuterFold:
    """One outer fold: its test flights, the selection, and the test predictions per seed of
    the selected model (``"selected"``) and the references (``"paper_lr"``, ``"mean"``)."""

    scheme: str
    index: int
    train_names: tuple[str, ...]
    test: tuple[Flight, ...]
    selection: Selection
    predictions: dict[str, dict[int, FloatArray]]


def _mae(pred: FloatArray, h: History, j: int) -> tuple[float, int]:
    """Sum of absolute errors and count over the exact labels of output ``j``."""
    ex = h.kind[:, j] == LABEL_EXACT
    return float(np.abs(pred[ex, j] - h.y[ex, j]).sum()), int(ex.sum())


def select(
    train: Sequence[Flight],
    cands: Sequence[Candidate],
    fit_predict: FitPredict,
    *,
    seed: int,
    inner_k: int = 3,
) -> Selection:
    """Choose among ``cands`` by inner CV on ``train`` only (pooled inner TTF MAE)."""
    sums = {c.name: [0.0, 0.0] for c in cands}
    counts = [0, 0]
    splits = inner_splits(train, inner_k)
    if not splits:
        raise ValueError("too few training flights for an inner CV")
    for itr, iva in splits:
        preds = fit_predict(cands, itr, iva, seed)
        h = History.from_flights(iva)
        for j in range(2):
            for c in cands:
                s, _n = _mae(preds[c.name], h, j)
                sums[c.name][j] += s
            counts[j] += _mae(np.zeros((h.n, 2)), h, j)[1]
    ttf = {k: v[0] / max(counts[0], 1) for k, v in sums.items()}
    up = {k: v[1] / max(counts[1], 1) for k, v in sums.items()}
    best = min(ttf.values())
    winner = next(c.name for c in cands if ttf[c.name] <= best + 1e-9)
    return Selection(winner, ttf, up, len(splits))


def nested(
    flights: Sequence[Flight],
    scheme: str,
    cands: Sequence[Candidate],
    fit_predict: FitPredict,
    *,
    seeds: Sequence[int],
    select_seed: int = 0,
    k: int = 4,
    inner_k: int = 3,
    splits: Sequence[tuple[list[Flight], list[Flight]]] | None = None,
    progress: Callable[[str], None] | None = None,
    fixed: str | None = None,
    reference: Candidate = PAPER_LR,
) -> list[OuterFold]:
    """The nested evaluation over the outer folds of ``scheme`` (or the given ``splits``).

    ``fixed``: no inner CV, this candidate in every fold (the frozen mode); ``reference``: the
    paper's linear regression as reported (fewer epochs only in tests)."""
    folds = list(splits) if splits is not None else outer_splits(flights, scheme, k)
    by_name = {c.name: c for c in cands}
    out: list[OuterFold] = []
    for i, (tr, te) in enumerate(folds):
        te_sorted = sorted(te, key=lambda f: f.name)
        sel = (
            Selection(fixed, {}, {}, 0)
            if fixed is not None
            else select(tr, cands, fit_predict, seed=select_seed, inner_k=inner_k)
        )
        winner = by_name[sel.winner]
        preds: dict[str, dict[int, FloatArray]] = {"selected": {}, "paper_lr": {}, "mean": {}}
        for seed in seeds:
            if winner.name == reference.name:
                winner = reference
            wanted = list(
                {winner.name: winner, reference.name: reference, MEAN.name: MEAN}.values()
            )
            p = fit_predict(wanted, tr, te_sorted, seed)
            preds["selected"][seed] = p[winner.name]
            preds["paper_lr"][seed] = p[reference.name]
            preds["mean"][seed] = p[MEAN.name]
        out.append(
            OuterFold(scheme, i + 1, tuple(f.name for f in tr), tuple(te_sorted), sel, preds)
        )
        if progress is not None:
            progress(f"{scheme} fold {i + 1}/{len(folds)}: selected {sel.winner}")
    return out
