"""Synthetic flights for the nested-evaluation tests (no data files)."""

from __future__ import annotations

import numpy as np

from companion.features.vectors import N_FEATURES, Flight

FAULTS = ("engine", "engine", "engine", "ailerons", "ailerons", "no_failure")


def flights(n: int = 12, seed: int = 0) -> list[Flight]:
    """``n`` flights over three days, faults cycling through ``FAULTS``; onset at 40-80 s."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        fault = FAULTS[i % len(FAULTS)]
        dur = float(rng.integers(90, 140))
        t = np.arange(1.0, dur + 1.0)
        onset = None if fault == "no_failure" else float(rng.integers(40, 80))
        x = rng.normal(size=(t.size, N_FEATURES))
        if onset is not None:
            x[t > onset, 14] += 3.0  # alt_error jumps after the onset
        out.append(
            Flight(
                f"f{i:02d}", fault, t, x, dur, onset, start_utc=f"2018-07-{18 + i % 3} 1{i % 10}:00"
            )
        )
    return out
