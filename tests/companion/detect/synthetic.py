"""A synthetic ALFA-like flight for the detector tests: raw-rate sample rows, 1-s vectors of
zeros, 70 s long (shared by the supervised and round-3 tests)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.features.samples import series_from_rows
from companion.features.vectors import N_FEATURES, Flight


def synthetic_flight(
    seed: int,
    fault: str,
    onset_s: float | None,
    t: npt.NDArray[np.float64],
    rows: npt.NDArray[np.float64],
) -> Flight:
    """Flight ``f{seed}`` of ``fault`` (``no_failure`` without an onset) with sample ``rows``
    at times ``t`` (columns: :data:`companion.features.samples.CHANNELS`)."""
    name = fault if onset_s else "no_failure"
    return Flight(
        f"f{seed}",
        name,
        np.arange(1.0, 71.0),
        np.zeros((70, N_FEATURES)),
        70.0,
        onset_s,
        samples=series_from_rows(t, rows),
    )
