"""The one labeller: ALFA flights (flown uptime), companion flights (given or unknown uptime)."""

from __future__ import annotations

import numpy as np

from companion.features.labels import (
    LABEL_EXACT,
    LABEL_LOWER,
    LABEL_UNKNOWN,
    flight_labels,
    label_rows,
)
from companion.features.vectors import N_FEATURES, Flight

T = np.array([1.0, 4.0, 7.0, 10.0])


def _four(onset_s: float | None) -> Flight:
    return Flight("f", "engine", T, np.zeros((T.size, N_FEATURES)), 12.0, onset_s)


def test_flown_uptime_is_the_time_flown_after_the_onset() -> None:
    lab = flight_labels(_four(5.0))
    assert lab.ttf_s.tolist() == [4.0, 1.0, 0.0, 0.0]
    assert lab.uptime_s.tolist() == [7.0, 7.0, 5.0, 2.0]  # 12 - max(t, 5)
    assert set(lab.ttf_kind) == {LABEL_EXACT} and set(lab.uptime_kind) == {LABEL_EXACT}


def test_reveal_before_the_onset_gives_lower_bounds_only() -> None:
    lab = flight_labels(_four(5.0), reveal_s=4.5)
    assert lab.ttf_s.tolist() == [3.5, 0.5, 0.0, 0.0]
    assert set(lab.ttf_kind) == {LABEL_LOWER} and set(lab.uptime_kind) == {LABEL_UNKNOWN}
    mid = flight_labels(_four(5.0), reveal_s=8.0)  # onset seen, end not: uptime lower bound
    assert mid.uptime_s.tolist() == [3.0, 3.0, 1.0, 0.0]
    assert set(mid.uptime_kind) == {LABEL_LOWER}


def test_no_failure_is_right_censored() -> None:
    lab = flight_labels(_four(None))
    assert lab.ttf_s.tolist() == [11.0, 8.0, 5.0, 2.0]
    assert set(lab.ttf_kind) == {LABEL_LOWER} and set(lab.uptime_kind) == {LABEL_UNKNOWN}


def test_given_or_unknown_uptime_of_a_companion_flight() -> None:
    given = label_rows(T, seen_s=10.0, onset_s=6.0, uptime=321.0)
    assert given.uptime_s.tolist() == [321.0] * 4 and set(given.uptime_kind) == {LABEL_EXACT}
    assert given.ttf_s.tolist() == [5.0, 2.0, 0.0, 0.0]
    unknown = label_rows(T, seen_s=10.0, onset_s=6.0, uptime="unknown")
    assert set(unknown.uptime_kind) == {LABEL_UNKNOWN} and set(unknown.ttf_kind) == {LABEL_EXACT}


# -- labels --------------------------------------------------------------------------------------


def _flight(onset: float | None, n: int = 10) -> Flight:
    t = np.arange(1.0, n + 1.0)
    return Flight("f", "engine", t, np.zeros((n, N_FEATURES)), float(n), onset)


def test_labels_failure_flight() -> None:
    lab = flight_labels(_flight(onset=6.0))
    assert lab.ttf_s.tolist() == [5, 4, 3, 2, 1, 0, 0, 0, 0, 0]
    assert lab.uptime_s.tolist() == [4, 4, 4, 4, 4, 4, 3, 2, 1, 0]
    assert (lab.ttf_kind == LABEL_EXACT).all() and (lab.uptime_kind == LABEL_EXACT).all()


def test_labels_censored_before_reveal_and_without_failure() -> None:
    early = flight_labels(_flight(onset=6.0), reveal_s=4.0)
    assert (early.ttf_kind == LABEL_LOWER).all() and (early.uptime_kind == LABEL_UNKNOWN).all()
    assert early.ttf_s[:4].tolist() == [3, 2, 1, 0]
    mid = flight_labels(_flight(onset=6.0), reveal_s=8.0)
    assert (mid.ttf_kind == LABEL_EXACT).all() and (mid.uptime_kind == LABEL_LOWER).all()
    none = flight_labels(_flight(onset=None))
    assert (none.ttf_kind == LABEL_LOWER).all() and (none.uptime_kind == LABEL_UNKNOWN).all()
    assert none.ttf_s[0] == 9.0
