"""Inner selection never sees the outer test flights; the winner is refitted and scored once."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from companion.features.vectors import Flight
from companion.predict.predictor import History
from tests.tools.nested.helpers import flights
from tools.experiments.nested.candidates import Candidate
from tools.experiments.nested.folds import fault_folds
from tools.experiments.nested.select import nested, select

FloatArray = npt.NDArray[np.float64]
GOOD = Candidate("prior", bin_s=1.0)
BAD = Candidate("prior", bin_s=2.0)
TIE = Candidate("prior", bin_s=3.0)


class Recorder:
    """A fake fit_predict: records what it was given; GOOD predicts the truth, BAD is 50 s off,
    TIE equals GOOD."""

    def __init__(self) -> None:
        self.calls: list[tuple[list[str], list[str], list[str]]] = []

    def __call__(
        self,
        cands: Sequence[Candidate],
        train: Sequence[Flight],
        targets: Sequence[Flight],
        seed: int,
    ) -> dict[str, FloatArray]:
        self.calls.append(
            ([c.name for c in cands], [f.name for f in train], [f.name for f in targets])
        )
        h = History.from_flights(list(targets))
        truth = np.where(h.kind == 0, h.y, 0.0)
        out = {"prior_b1": truth, "prior_b2": truth + 50.0, "prior_b3": truth.copy()}
        out["mean"] = np.full_like(truth, 30.0)
        out["paper_lr"] = truth + 10.0
        return {c.name: out[c.name] for c in cands}


def test_inner_selection_never_sees_outer_test_flights() -> None:
    fl = flights(12)
    rec = Recorder()
    splits = fault_folds(fl, 4)
    folds = nested(fl, "fault", [BAD, GOOD, TIE], rec, seeds=[0, 1], splits=splits)
    assert [f.selection.winner for f in folds] == ["prior_b1"] * 4
    # folds run one after the other: 3 inner-CV calls, then one refit per seed
    assert len(rec.calls) == 4 * (3 + 2)
    for i, ((tr, te), fold) in enumerate(zip(splits, folds, strict=True)):
        outer_train = {f.name for f in tr}
        outer_test = {f.name for f in te}
        inner, refits = rec.calls[5 * i : 5 * i + 3], rec.calls[5 * i + 3 : 5 * i + 5]
        for names, train, targets in inner:
            assert set(names) == {"prior_b1", "prior_b2", "prior_b3"}
            assert set(train) <= outer_train and set(targets) <= outer_train
            assert not (set(train) | set(targets)) & outer_test
        assert set().union(*(set(t) for _, _, t in inner)) == outer_train
        for names, train, targets in refits:  # the winner + references, whole outer train
            assert set(names) == {"prior_b1", "paper_lr", "mean"}
            assert set(train) == outer_train and set(targets) == outer_test
        assert fold.selection.inner_folds == 3
        assert set(fold.predictions["selected"]) == {0, 1}


def test_selection_takes_the_lowest_inner_mae_and_ties_go_to_the_declared_order() -> None:
    fl = flights(9)
    sel = select(fl, [TIE, GOOD, BAD], Recorder(), seed=0, inner_k=3)
    assert sel.winner == "prior_b3"  # TIE == GOOD, declared first
    assert sel.inner_ttf_mae_s["prior_b1"] == 0.0
    assert abs(sel.inner_ttf_mae_s["prior_b2"] - 50.0) < 1e-9
