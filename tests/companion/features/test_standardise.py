"""The standardiser: masks of missing and unobserved features, federated moments."""

from __future__ import annotations

import numpy as np
import pytest

from companion.features.standardise import Standardiser, moments
from companion.features.vectors import (
    N_FEATURES,
)

# -- standardiser --------------------------------------------------------------------------------


def test_standardiser_masks_missing_and_unobserved_features() -> None:
    rng = np.random.default_rng(0)
    x = np.full((50, N_FEATURES), np.nan)
    x[:, 0] = rng.normal(5.0, 2.0, 50)
    x[:, 1] = 3.0  # constant: carries nothing
    std = Standardiser.fit(x)
    assert std.observed[0] and not std.observed[1] and not std.observed[2]
    probe = np.full((2, N_FEATURES), 1.0)
    probe[1, 0] = np.nan
    z, mask = std.transform(probe)
    assert z[0, 0] == pytest.approx((1.0 - x[:, 0].mean()) / x[:, 0].std(ddof=1))
    assert z[1, 0] == 0.0 and mask[1, 0] == 0.0 and mask[0, 0] == 1.0
    assert (z[:, 1:] == 0).all() and (mask[:, 1:] == 0).all()  # never observed: switched off
    again = Standardiser.from_arrays(std.to_arrays())
    np.testing.assert_array_equal(again.transform(probe)[0], z)


def test_standardiser_from_summed_moments_equals_fit_on_all() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(100.0, 10.0, (80, N_FEATURES))
    a, b = moments(x[:30]), moments(x[30:])
    merged = Standardiser.from_moments(*(p + q for p, q in zip(a, b, strict=True)))
    whole = Standardiser.fit(x)
    np.testing.assert_allclose(merged.mean, whole.mean)
    np.testing.assert_allclose(merged.std, whole.std, rtol=1e-9)
