"""Round 5's novelty count: how many features leave this flight's own range at once.

Over the causal features of :class:`~companion.detect.features.FeatureTracker` (after its
warm-up), each feature of :attr:`RangeModel.features` keeps the range ``[lo, hi]`` of its
values at least ``lag_s`` old; at each row a feature is *out* when its value is above
``hi + margin * (hi - lo)`` or below ``lo - margin * (hi - lo)``, and ``n`` is the number of
out features. The (latched) alarm is the first row with ``n >= k`` on every row of the last
``hold_s`` seconds, no earlier than ``lag_s + span_s`` after the first warm row. Nothing is
fitted across flights: the ranges are the flight's own (self-normalising, like round 1's
CUSUM), only the settings are chosen (docs/detection.md, round 5).

:class:`RangeScorer` runs it live (inside :class:`~companion.detect.core.OnlineDetector`);
:func:`range_counts` and :func:`first_alarms` are the same arithmetic vectorised over a
flight's feature rows (offline; tested equal to the live path).

Examples
--------
>>> import numpy as np
>>> t = np.arange(6.0)
>>> x = np.array([[0.0], [1.0], [0.5], [0.2], [3.0], [0.4]])
>>> range_counts(t, x, margin=0.0, lag_s=1.0).tolist()
[0, 1, 0, 0, 1, 0]
>>> first_alarms(t, np.array([0, 0, 1, 1, 1, 0]), hold_s=1.0, ks=(1, 2), t_min_s=0.0)
{1: 3.0, 2: None}
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from companion.detect.features import FEATURE_INDEX, FeatureTracker, channel_of
from companion.features.vectors import FloatArray

SPAN_S = 20.0
"""Seconds of range (after ``lag_s``) before the first alarm is allowed (pre-registered)."""


@dataclass(frozen=True)
class RangeModel:
    """Settings of the novelty count (module doc); ``kind`` tags it in JSON."""

    features: tuple[str, ...]
    margin: float = 0.0
    lag_s: float = 2.0
    hold_s: float = 0.0
    k: int = 8
    span_s: float = SPAN_S
    feature_set: str = ""
    kind: str = "range"

    def __post_init__(self) -> None:
        if not self.features or any(f not in FEATURE_INDEX for f in self.features):
            raise ValueError("range model: features must be known feature names")
        if not self.margin >= 0 or not self.hold_s >= 0 or not self.span_s >= 0:
            raise ValueError("range model: margin, hold_s and span_s must be >= 0")
        if not self.lag_s > 0:
            raise ValueError("range model: lag_s must be positive")
        if not isinstance(self.k, int) or self.k < 1:
            raise ValueError("range model: k must be an integer >= 1")

    @property
    def threshold(self) -> float:
        """The alarm level of :attr:`RangeScorer.s` (for plots, like the log-odds models)."""
        return float(self.k)


class RangeScorer:
    """One flight's live novelty count (the interface of :class:`~.logit.ModelScorer`)."""

    def __init__(self, model: RangeModel, *, warmup_s: float, rls_tau_s: float) -> None:
        self.model = model
        self.tracker = FeatureTracker(warmup_s=warmup_s, rls_tau_s=rls_tau_s)
        self._cols = [FEATURE_INDEX[f] for f in model.features]
        n = len(self._cols)
        self._lo = [math.nan] * n
        self._hi = [math.nan] * n
        self._pending: deque[tuple[float, list[float]]] = deque()
        self._recent: deque[tuple[float, int]] = deque()
        self._t_first: float | None = None
        self._fired = False
        self._excess: list[tuple[float, int]] = []
        self.s = 0.0

    def _fold(self, x: list[float]) -> None:
        for i, v in enumerate(x):
            if math.isfinite(v):
                lo, hi = self._lo[i], self._hi[i]
                self._lo[i] = v if math.isnan(lo) else min(lo, v)
                self._hi[i] = v if math.isnan(hi) else max(hi, v)

    def step(self, values: Mapping[str, float], t_s: float) -> float:
        """Fold in one sample; the held count after it."""
        m = self.model
        self.tracker.update(values, t_s)
        if not self.tracker.warm(t_s):
            return self.s
        feats = self.tracker.values()
        x = [feats[c] for c in self._cols]
        if self._t_first is None:
            self._t_first = t_s
        cut = t_s - m.lag_s
        while self._pending and self._pending[0][0] <= cut:
            self._fold(self._pending.popleft()[1])
        excess: list[tuple[float, int]] = []
        for i, v in enumerate(x):
            lo, hi = self._lo[i], self._hi[i]
            w = hi - lo
            if v > hi + m.margin * w:
                excess.append(((v - hi) / w if w > 0 else math.inf, i))
            elif v < lo - m.margin * w:
                excess.append(((lo - v) / w if w > 0 else math.inf, i))
        self._excess = excess
        self._pending.append((t_s, x))
        self._recent.append((t_s, len(excess)))
        while self._recent[0][0] < t_s - m.hold_s:
            self._recent.popleft()
        self.s = float(min(n for _, n in self._recent))
        if self.s >= m.k and t_s >= self._t_first + m.lag_s + m.span_s:
            self._fired = True
        return self.s

    def fired(self) -> bool:
        """The count has reached ``k`` (held, after the span)."""
        return self._fired

    def fired_head(self) -> str:
        """No heads: ``""``."""
        return ""

    def top_channels(self, n: int = 3) -> tuple[str, ...]:
        """Channels of the features furthest out of their range now (relative to its width)."""
        out: list[str] = []
        for _, i in sorted(self._excess, key=lambda e: -e[0]):
            c = channel_of(self.model.features[i])
            if c not in out:
                out.append(c)
            if len(out) >= n:
                break
        return tuple(out)


def range_counts(t: FloatArray, x: FloatArray, *, margin: float, lag_s: float) -> np.ndarray:
    """Per row of ``x`` (rows x features at times ``t``) the number of out features (module
    doc), as :class:`RangeScorer` counts them."""
    if not t.size:
        return np.zeros(0, dtype=np.int64)
    hi = np.fmax.accumulate(x, axis=0)
    lo = np.fmin.accumulate(x, axis=0)
    j = np.searchsorted(t, t - lag_s, side="right") - 1
    have = j >= 0
    jj = np.maximum(j, 0)
    h = np.where(have[:, None], hi[jj], np.nan)
    lw = np.where(have[:, None], lo[jj], np.nan)
    w = h - lw
    with np.errstate(invalid="ignore"):
        out = (x > h + margin * w) | (x < lw - margin * w)
    counts: np.ndarray = out.sum(axis=1)
    return counts


def first_alarms(
    t: FloatArray, n: np.ndarray, *, hold_s: float, ks: Sequence[int], t_min_s: float
) -> dict[int, float | None]:
    """Per ``k`` the first time with ``n >= k`` on every row of the last ``hold_s`` s and
    ``t >= t_min_s`` (``None``: never)."""
    out: dict[int, float | None] = {}
    if not t.size:
        return {k: None for k in ks}
    start = np.searchsorted(t, t - hold_s, side="left")
    ok_t = t >= t_min_s
    idx = np.arange(t.size)
    for k in ks:
        cs = np.concatenate([[0], np.cumsum(n < k)])
        held = (cs[idx + 1] - cs[start]) == 0
        hit = np.flatnonzero(held & ok_t)
        out[k] = float(t[hit[0]]) if hit.size else None
    return out
