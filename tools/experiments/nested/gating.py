"""The detector-gated variant: time to failure 0 from the online detector's first alarm on.

The detector is the detect engineer's ``companion.detect.offline`` (shared interface of issue
15: ``fit_detector(flights, *, seed) -> DetectorConfig`` chosen on training flights only, and
``alarm_time_s(flight, cfg) -> float | None`` on the flight's own clock). It is what the live
companion does too: a detection sets time to failure to 0.

The gated candidates are part of the prediction protocol fixed before its scores (commit
a275f8c), with round 1's per-flight CUSUM: :class:`SharedDetector` pins that family
(``family="cusum"``), so detection rounds that ship another detector do not change the
prediction experiment's candidates, its figures or the shipped predictor it rebuilds.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from companion.features.vectors import Flight

FloatArray = npt.NDArray[np.float64]


class Detector(Protocol):
    """What the gated candidates need from a detector (the shared interface)."""

    def fit(self, flights: Sequence[Flight], *, seed: int) -> Any:
        """Settings chosen on these (training) flights only."""

    def alarm(self, flight: Flight, cfg: Any) -> float | None:
        """First alarm, seconds on the flight's clock; ``None``: no alarm."""


@dataclass(frozen=True)
class SharedDetector:
    """:class:`Detector` backed by ``companion.detect.offline`` (imported lazily)."""

    module: str = "companion.detect.offline"
    family: str = "cusum"

    def fit(self, flights: Sequence[Flight], *, seed: int) -> Any:
        """``fit_detector(flights, seed=seed, family=self.family)``."""
        fit = importlib.import_module(self.module).fit_detector
        return fit(list(flights), seed=seed, family=self.family)

    def alarm(self, flight: Flight, cfg: Any) -> float | None:
        """``alarm_time_s(flight, cfg)``."""
        t = importlib.import_module(self.module).alarm_time_s(flight, cfg)
        return None if t is None else float(t)

    def warm(self, flights: Sequence[Flight]) -> None:
        """Fill the detector's per-flight cache (``crossing_table``, cached per Flight object)
        for ``flights`` now: forked workers inherit it instead of each building its own; a
        no-op if the module keeps no such cache. The fits are unchanged."""
        table = getattr(importlib.import_module(self.module), "crossing_table", None)
        if callable(table):
            for f in flights:
                table(f)


def shared_detector() -> SharedDetector | None:
    """The shared detector, or ``None`` when ``companion.detect.offline`` is not installed."""
    try:
        mod = importlib.import_module("companion.detect.offline")
    except ImportError:
        return None
    if not (hasattr(mod, "fit_detector") and hasattr(mod, "alarm_time_s")):
        return None
    return SharedDetector()


def gate(pred: FloatArray, flights: Sequence[Flight], alarms: Sequence[float | None]) -> FloatArray:
    """``pred`` (rows of ``flights`` in order) with time to failure 0 where ``t_s >= alarm``.

    Examples
    --------
    >>> f = Flight("a", "engine", np.array([1.0, 2.0, 3.0]), np.zeros((3, 22)), 3.0, 2.0)
    >>> gate(np.full((3, 2), 9.0), [f], [2.0])[:, 0].tolist()
    [9.0, 0.0, 0.0]
    """
    out = pred.copy()
    start = 0
    for f, a in zip(flights, alarms, strict=True):
        n = f.t_s.size
        if a is not None:
            rows = np.arange(start, start + n)[f.t_s >= a]
            out[rows, 0] = 0.0
        start += n
    return out


class CachedDetector:
    """A :class:`Detector` that fits once per set of training flights (by name) with a fixed
    ``seed`` (the detector is deterministic; the nested loop asks for the same training sets
    several times: central models, WCFL variants, every seed)."""

    def __init__(self, inner: Detector, seed: int = 0) -> None:
        self.inner = inner
        self.seed = seed
        self._fits: dict[tuple[str, ...], Any] = {}
        self.fits = 0

    def fit(self, flights: Sequence[Flight], *, seed: int) -> Any:
        """The inner detector's settings for these flights (cached; ``seed`` ignored)."""
        key = tuple(sorted(f.name for f in flights))
        if key not in self._fits:
            self._fits[key] = self.inner.fit(flights, seed=self.seed)
            self.fits += 1
        return self._fits[key]

    def alarm(self, flight: Flight, cfg: Any) -> float | None:
        """The inner detector's first alarm."""
        return self.inner.alarm(flight, cfg)

    def warm(self, flights: Sequence[Flight]) -> None:
        """The inner detector's ``warm(flights)``, if it has one."""
        warm = getattr(self.inner, "warm", None)
        if callable(warm):
            warm(flights)
