"""Outer and inner folds over flights (a flight is never split across folds).

Examples
--------
>>> from companion.features.vectors import Flight
>>> import numpy as np
>>> fl = [Flight(f"f{i}", "engine" if i % 2 else "rudder", np.ones(1), np.zeros((1, 22)),
...              1.0, None, start_utc=f"2018-07-{18 + i % 3} 10:00") for i in range(6)]
>>> [[f.name for f in te] for _, te in fault_folds(fl, 3)]
[['f1', 'f0'], ['f3', 'f2'], ['f5', 'f4']]
>>> [len(te) for _, te in day_folds(fl)]
[2, 2, 2]
"""

from __future__ import annotations

import random
from collections.abc import Sequence

from companion.features.vectors import Flight

Split = tuple[list[Flight], list[Flight]]


def fault_folds(flights: Sequence[Flight], k: int, seed: int | None = None) -> list[Split]:
    """``k`` folds stratified by fault type: within each fault (name order, or shuffled by
    ``random.Random(seed)`` fault by fault in name order when ``seed`` is given) flight ``i``
    goes to fold ``i % k``; faults in name order. Same rule as issue 5's cross-validation; the
    one fold rule of every experiment (prediction, detection, calibration)."""
    if k < 2:
        raise ValueError("need k >= 2 folds")
    by: dict[str, list[Flight]] = {}
    for f in sorted(flights, key=lambda f: f.name):
        by.setdefault(f.fault, []).append(f)
    if seed is not None:
        rng = random.Random(seed)
        for fault in sorted(by):
            rng.shuffle(by[fault])
    out: list[Split] = []
    for r in range(k):
        tr: list[Flight] = []
        te: list[Flight] = []
        for fault in sorted(by):
            for i, f in enumerate(by[fault]):
                (te if i % k == r else tr).append(f)
        out.append((tr, te))
    return out


def day_of(flight: Flight) -> str:
    """The flying day (UTC date of the start time)."""
    return str(flight.start_utc)[:10]


def day_folds(flights: Sequence[Flight]) -> list[Split]:
    """Leave one flying day out: one fold per UTC start date, in date order."""
    days = sorted({day_of(f) for f in flights})
    return [
        ([f for f in flights if day_of(f) != d], [f for f in flights if day_of(f) == d])
        for d in days
    ]


def outer_splits(flights: Sequence[Flight], scheme: str, k: int = 4) -> list[Split]:
    """Outer folds: ``"fault"`` (``k``-fold stratified) or ``"day"`` (leave one day out)."""
    if scheme == "fault":
        return fault_folds(flights, k)
    if scheme == "day":
        return day_folds(flights)
    raise ValueError(f"unknown outer scheme {scheme!r} (fault or day)")


def inner_splits(train: Sequence[Flight], k: int = 3) -> list[Split]:
    """Inner folds of an outer training set: ``k``-fold stratified by fault (by flight).
    Folds without a validation flight are dropped (tiny training sets)."""
    return [(tr, va) for tr, va in fault_folds(train, min(k, max(2, len(train)))) if va and tr]
