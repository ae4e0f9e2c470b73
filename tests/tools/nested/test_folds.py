"""Outer and inner folds: by flight, every flight held out once, stratified, days intact."""

from __future__ import annotations

from collections import Counter

from tests.tools.nested.helpers import flights
from tools.experiments.nested.folds import day_folds, day_of, fault_folds, inner_splits


def test_fault_folds_hold_every_flight_out_once_and_stratify() -> None:
    fl = flights(12)
    folds = fault_folds(fl, 4)
    held = [f.name for _, te in folds for f in te]
    assert sorted(held) == sorted(f.name for f in fl)
    for tr, te in folds:
        assert not {f.name for f in tr} & {f.name for f in te}
        assert len(tr) + len(te) == len(fl)
        # 6 engine flights over 4 folds: 1 or 2 per fold
        assert Counter(f.fault for f in te)["engine"] in (1, 2)


def test_day_folds_are_whole_days() -> None:
    fl = flights(12)
    folds = day_folds(fl)
    assert len(folds) == 3
    for tr, te in folds:
        assert len({day_of(f) for f in te}) == 1
        assert day_of(te[0]) not in {day_of(f) for f in tr}


def test_inner_splits_stay_inside_the_outer_training_set() -> None:
    fl = flights(12)
    for tr, te in fault_folds(fl, 4):
        outer_test = {f.name for f in te}
        inner = inner_splits(tr, 3)
        assert len(inner) == 3
        seen = set()
        for itr, iva in inner:
            names = {f.name for f in itr} | {f.name for f in iva}
            assert not names & outer_test
            assert not {f.name for f in itr} & {f.name for f in iva}
            seen |= {f.name for f in iva}
        assert seen == {f.name for f in tr}
