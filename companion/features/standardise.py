"""z-score standardisation of feature vectors, fitted on training vectors only (pure).

ALFA *processed* CSVs carry velocity, angular velocity, linear acceleration and the three nav
errors only: magnetic field, pressure, temperature, wp_dist, battery and energy are *missing*
there (``NaN``), never zero. How missing values reach a model is decided in one place,
:class:`Standardiser`: ``transform`` returns z-scores with missing values imputed at the training
mean (z = 0) **and** a presence mask (1 = measured), so the model always sees which values were
imputed; a feature never observed in the training data is switched off entirely (z = 0 and
mask = 0 at inference too), because a model cannot have learnt anything about it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.features.vectors import N_FEATURES, FeatureError, FeatureVector, FloatArray


def stack(vectors: Sequence[FeatureVector]) -> tuple[FloatArray, FloatArray]:
    """``(t_s, x)`` arrays of a vector sequence."""
    if not vectors:
        return np.zeros(0), np.zeros((0, N_FEATURES))
    return np.array([v.t_s for v in vectors]), np.array([v.values for v in vectors])


@dataclass(frozen=True, eq=False)
class Standardiser:
    """z-score statistics of the training vectors (``NaN`` ignored), serialisable.

    Attributes
    ----------
    mean, std : array (F,)
        Per-feature training mean and standard deviation (``std`` 1 where unobserved).
    observed : array (F,) of bool
        Features with at least two finite, non-constant training values; the others are switched
        off (z = 0 and mask = 0) in :meth:`transform`.
    """

    mean: FloatArray
    std: FloatArray
    observed: npt.NDArray[np.bool_]

    @classmethod
    def fit(cls, x: FloatArray) -> Standardiser:
        """Fit on training vectors ``x`` (n, F) with ``NaN`` for missing values."""
        return cls.from_moments(*moments(x))

    @classmethod
    def from_moments(
        cls, count: FloatArray, total: FloatArray, total_sq: FloatArray
    ) -> Standardiser:
        """Build from summed moments (``moments`` of several clients added: federated fit)."""
        n = np.asarray(count, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, total / np.maximum(n, 1.0), 0.0)
            var = np.where(n > 1, (total_sq - n * mean**2) / np.maximum(n - 1.0, 1.0), 0.0)
        std = np.sqrt(np.maximum(var, 0.0))
        observed = (n > 1) & (std > 1e-12 * np.maximum(1.0, np.abs(mean)))
        return cls(mean, np.where(observed, std, 1.0), observed)

    def transform(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(z, mask)``: z-scores with missing/unobserved -> 0 and the presence mask (0/1)."""
        x = np.asarray(x, dtype=np.float64)
        present = np.isfinite(x) & self.observed
        z = np.where(present, (np.nan_to_num(x) - self.mean) / self.std, 0.0)
        return z, present.astype(np.float64)

    def to_arrays(self) -> dict[str, FloatArray]:
        """Plain arrays for ``np.savez``."""
        return {
            "std_mean": self.mean,
            "std_std": self.std,
            "std_observed": self.observed.astype(np.float64),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, Any]) -> Standardiser:
        """Inverse of :meth:`to_arrays` (raises ``FeatureError`` on a shape mismatch)."""
        mean = np.asarray(arrays["std_mean"], dtype=np.float64)
        std = np.asarray(arrays["std_std"], dtype=np.float64)
        obs = np.asarray(arrays["std_observed"]) > 0.5
        if not (mean.shape == std.shape == obs.shape == (N_FEATURES,)):
            raise FeatureError(f"standardiser has {mean.shape} features, expected {N_FEATURES}")
        return cls(mean, std, obs)


def moments(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-feature (count, sum, sum of squares) of the finite values of ``x`` (n, F)."""
    x = np.asarray(x, dtype=np.float64).reshape(-1, N_FEATURES)
    fin = np.isfinite(x)
    v = np.where(fin, x, 0.0)
    return fin.sum(axis=0).astype(np.float64), v.sum(axis=0), (v * v).sum(axis=0)
