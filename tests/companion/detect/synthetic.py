"""A synthetic ALFA-like flight for the detector tests: raw-rate sample rows, 1-s vectors of
zeros (shared by the detector tests)."""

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
    duration_s: int = 70,
) -> Flight:
    """Flight ``f{seed}`` of ``fault`` (``no_failure`` without an onset), ``duration_s`` long,
    with sample ``rows`` at times ``t`` (columns: :data:`companion.features.samples.CHANNELS`)."""
    name = fault if onset_s else "no_failure"
    return Flight(
        f"f{seed}",
        name,
        np.arange(1.0, duration_s + 1.0),
        np.zeros((duration_s, N_FEATURES)),
        float(duration_s),
        onset_s,
        samples=series_from_rows(t, rows),
    )
