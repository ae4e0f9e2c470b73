"""Round 3 of docs/detection.md: one-vs-rest fault heads and the commanded-descent gate.

* :class:`HeadsModel`: two (or more) logistic heads, each trained one-vs-rest on its own fault
  types (``engine``; ``surface`` = ailerons, elevator, rudder), each with its own log-odds
  CUSUM allowance/threshold; the detector alarms on the *first* head whose CUSUM reaches its
  threshold (its score is ``max_i S_i / h_i``, so the threshold is 1).
* the gate: while the commanded climb rate (:data:`~companion.detect.features.CLIMB_CMD`) is
  below :data:`GATE_CLIMB_M_S` (a commanded descent, e.g. a landing approach) the CUSUM only
  drains: ``S <- max(0, S + min(l - c, 0) * dt)``.

Examples
--------
>>> import numpy as np
>>> x = np.full((3, len(FEATURES)), np.nan)
>>> x[:, FEATURE_INDEX[CLIMB_CMD]] = [0.0, -2.0, np.nan]
>>> gate_mask(x).tolist()
[False, True, False]
>>> head_of("engine"), head_of("rudder")
('engine', 'surface')
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.detect.features import CLIMB_CMD, FEATURE_INDEX, FEATURES  # noqa: F401 (doctest)
from companion.detect.logit import LogitModel
from companion.features.vectors import FloatArray

GATE_CLIMB_M_S = -1.0
"""Commanded climb rate below this (m/s, up positive) is a commanded descent: gated (fixed in
the round-3 pre-registration, not tuned)."""
CLIMB_IDX = FEATURE_INDEX[CLIMB_CMD]
HEADS: tuple[str, ...] = ("engine", "surface")
"""Head names; :func:`head_of` maps a fault type to its head."""


def head_of(fault: str) -> str:
    """The head a fault type belongs to: ``engine`` or ``surface`` (every control surface)."""
    return "engine" if fault == "engine" else "surface"


def is_gated(values: Sequence[float]) -> bool:
    """Commanded descent now (``NaN``: not gated)."""
    return bool(values[CLIMB_IDX] < GATE_CLIMB_M_S)


def gate_mask(x_full: FloatArray) -> npt.NDArray[np.bool_]:
    """:func:`is_gated` per row of full feature vectors (offline)."""
    return np.asarray(x_full[:, CLIMB_IDX] < GATE_CLIMB_M_S, dtype=bool)


@dataclass(frozen=True)
class HeadsModel:
    """One-vs-rest logistic heads (each its own ``allowance``/``threshold``), alarm on the first.

    Attributes
    ----------
    heads : tuple of LogitModel
    names : tuple of str
        Head names (:data:`HEADS`), the detection's fault hint.
    gate : bool
        The commanded-descent gate (applies to every head).
    threshold : float
        1: the score is ``max_i S_i / h_i``.
    """

    heads: tuple[LogitModel, ...]
    names: tuple[str, ...]
    gate: bool = False
    label_window_s: float = 10.0
    feature_set: str = ""
    kind: str = "heads"
    allowance: float = 0.0
    threshold: float = 1.0

    def __post_init__(self) -> None:
        if not self.heads or len(self.heads) != len(self.names):
            raise ValueError("heads model: heads and names must match and not be empty")
