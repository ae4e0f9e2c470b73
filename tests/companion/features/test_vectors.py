"""The 1-s range merge."""

from __future__ import annotations

import math

import numpy as np

from companion.features.vectors import (
    N_FEATURES,
    merge_seconds,
)

# -- merge ---------------------------------------------------------------------------------------


def test_merge_seconds_means_finite_samples_per_second() -> None:
    t = np.array([0.1, 0.5, 0.9, 1.2, 3.5])
    x = np.full((5, N_FEATURES), np.nan)
    x[:, 0] = [1.0, 2.0, np.nan, 10.0, 7.0]
    x[0, 1] = 4.0
    t_end, means, counts = merge_seconds(t[::-1], x[::-1])  # order does not matter
    assert t_end.tolist() == [1.0, 2.0, 4.0]
    assert means[:, 0].tolist() == [1.5, 10.0, 7.0]
    assert means[0, 1] == 4.0 and math.isnan(means[1, 1])
    assert counts.tolist() == [3, 1, 1]
