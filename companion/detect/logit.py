"""The supervised detector's model and its online alarm (sans-IO): log-odds, then a CUSUM.

A :class:`LogitModel` is an L2-penalised logistic regression on standardised
:mod:`companion.detect.features` (fitted on training flights, :func:`fit_logistic`); online,
:class:`ModelScorer` turns each sample into the log-odds ``l`` that the flight is in its first
seconds after a fault, and integrates ``S <- max(0, S + (l - allowance) * dt)`` (``dt`` capped
at 1 s; Page's CUSUM on the log-likelihood ratio, as round 1 on z-scores) until
``S >= threshold`` (log-odds·s).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = rng.normal(size=(400, 2)); y = (x[:, 0] > 0.5).astype(float)
>>> w, b = fit_logistic(x, y, lam=1.0)
>>> bool(w[0] > 1.0 and abs(w[1]) < 0.5)
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.detect.features import FEATURE_INDEX, FeatureTracker, channel_of
from companion.detect.trees import TreeModel
from companion.features.vectors import FloatArray

if TYPE_CHECKING:
    from companion.detect.heads import HeadsModel

DT_MAX_S = 1.0


@dataclass(frozen=True)
class LogitModel:
    """A fitted per-sample fault model and its alarm settings.

    Attributes
    ----------
    features : tuple of str
        Names of :data:`companion.detect.features.FEATURES` used, in weight order.
    center, scale : tuple of float
        Standardisation ``(f - center) / scale`` (a missing feature counts as ``center``).
    weights : tuple of float
        Logistic weights on the standardised features.
    bias : float
    allowance : float
        CUSUM allowance ``c`` on the log-odds.
    threshold : float
        Alarm threshold ``h`` (log-odds·s).
    label_window_s : float
        The ``W`` it was trained with (samples in [onset, onset + W] were positives).
    feature_set : str
        Name of the pre-registered feature set (``"A"``, ``"B"``, ``"C"``, ``"P"``).
    kind : str
        ``"logit"`` (:class:`~companion.detect.trees.TreeModel` says ``"trees"``).
    gate : bool
        Round 3's commanded-descent gate (:mod:`companion.detect.heads`): while on, the CUSUM
        only drains.
    """

    features: tuple[str, ...]
    center: tuple[float, ...]
    scale: tuple[float, ...]
    weights: tuple[float, ...]
    bias: float
    allowance: float = 2.0
    threshold: float = 1.0
    label_window_s: float = 10.0
    feature_set: str = ""
    kind: str = "logit"
    gate: bool = False

    def __post_init__(self) -> None:
        n = len(self.features)
        if not n or not (len(self.center) == len(self.scale) == len(self.weights) == n):
            raise ValueError("logit model: features, center, scale and weights must match")
        unknown = [f for f in self.features if f not in FEATURE_INDEX]
        if unknown:
            raise ValueError(f"logit model: unknown features {unknown}")
        if not self.threshold > 0 or any(not s > 0 for s in self.scale):
            raise ValueError("logit model: threshold and scales must be positive")

    def log_odds(self, values: Sequence[float]) -> tuple[float, list[float]]:
        """Log-odds for a :data:`~companion.detect.features.FEATURES` vector, and the terms."""
        terms: list[float] = []
        for name, c, s, w in zip(self.features, self.center, self.scale, self.weights, strict=True):
            v = values[FEATURE_INDEX[name]]
            terms.append(0.0 if math.isnan(v) else w * (v - c) / s)
        return self.bias + sum(terms), terms

    def log_odds_rows(self, x_full: FloatArray) -> FloatArray:
        """Vectorised :meth:`log_odds` over rows of full feature vectors (offline)."""
        cols = [FEATURE_INDEX[f] for f in self.features]
        z = (x_full[:, cols] - np.asarray(self.center)) / np.asarray(self.scale)
        z = np.where(np.isnan(z), 0.0, z)
        return np.asarray(self.bias + z @ np.asarray(self.weights), dtype=np.float64)


def fit_logistic(
    x: FloatArray,
    y: FloatArray,
    *,
    lam: float = 1.0,
    sample_weight: FloatArray | None = None,
    iters: int = 30,
) -> tuple[FloatArray, float]:
    """L2-penalised logistic regression by Newton's method (intercept not penalised).

    The penalty is ``lam / 2 * |w|^2`` against the weighted mean log-loss times the number of
    rows (weights normalised to mean 1), so ``lam`` acts like ``lam`` pseudo-observations.
    """
    n, d = x.shape
    sw = np.ones(n) if sample_weight is None else sample_weight * (n / sample_weight.sum())
    xa = np.hstack([x, np.ones((n, 1))])
    beta = np.zeros(d + 1)
    pen = np.full(d + 1, lam)
    pen[-1] = 0.0
    for _ in range(iters):
        eta = np.clip(xa @ beta, -30, 30)
        p = 1.0 / (1.0 + np.exp(-eta))
        g = xa.T @ (sw * (p - y)) + pen * beta
        h = (xa * (sw * p * (1 - p))[:, None]).T @ xa + np.diag(pen + 1e-9)
        step = np.linalg.solve(h, g)
        beta = beta - step
        if float(np.max(np.abs(step))) < 1e-8:
            break
    return beta[:-1].astype(np.float64), float(beta[-1])


FaultModel = LogitModel | TreeModel
"""A per-sample fault model the detector can run (round 2 of docs/detection.md)."""


class ModelScorer:
    """One flight's online alarm from a :data:`FaultModel` or a
    :class:`~companion.detect.heads.HeadsModel` (latched by the caller).

    Each head ``i`` integrates its own ``S_i``; :attr:`s` is ``S`` (one head) or
    ``max_i S_i / h_i`` (heads), :meth:`fired` says whether a head reached its threshold.
    """

    def __init__(
        self, model: FaultModel | HeadsModel, *, warmup_s: float, rls_tau_s: float
    ) -> None:
        from companion.detect.heads import HeadsModel, is_gated

        self.model = model
        self.tracker = FeatureTracker(warmup_s=warmup_s, rls_tau_s=rls_tau_s)
        self._heads: tuple[FaultModel, ...]
        if isinstance(model, HeadsModel):
            self._heads, self._names = model.heads, model.names
            self._gate = model.gate
        else:
            self._heads, self._names = (model,), ("",)
            self._gate = isinstance(model, LogitModel) and model.gate
        self._is_gated = is_gated
        self._multi = isinstance(model, HeadsModel)
        self.s_heads = [0.0] * len(self._heads)
        self.s = 0.0
        self.log_odds = math.nan
        self._last_eval: float | None = None
        self._terms: list[list[float]] = [[] for _ in self._heads]

    def step(self, values: Mapping[str, float], t_s: float) -> float:
        """Fold in one sample; the score (``S``, or ``max_i S_i / h_i``) after it."""
        self.tracker.update(values, t_s)
        if not self.tracker.warm(t_s):
            return self.s
        feats = self.tracker.values()
        gated = self._gate and self._is_gated(feats)
        dt = 0.0 if self._last_eval is None else min(max(t_s - self._last_eval, 0.0), DT_MAX_S)
        for i, head in enumerate(self._heads):
            lo, self._terms[i] = head.log_odds(feats)
            if i == 0:
                self.log_odds = lo
            if self._last_eval is not None:
                inc = (lo - head.allowance) * dt
                if gated:
                    inc = min(inc, 0.0)
                self.s_heads[i] = max(0.0, self.s_heads[i] + inc)
        self._last_eval = t_s
        if self._multi:
            self.s = max(s / h.threshold for s, h in zip(self.s_heads, self._heads, strict=True))
        else:
            self.s = self.s_heads[0]
        return self.s

    def fired(self) -> bool:
        """Some head's ``S_i`` has reached its threshold."""
        return any(s >= h.threshold for s, h in zip(self.s_heads, self._heads, strict=True))

    def fired_head(self) -> str:
        """Name of the head with the largest ``S_i / h_i`` (``""``: single model)."""
        i = max(range(len(self._heads)), key=lambda j: self.s_heads[j] / self._heads[j].threshold)
        return self._names[i]

    def top_channels(self, n: int = 3) -> tuple[str, ...]:
        """Channels of the largest positive log-odds terms now of the leading head."""
        k = max(range(len(self._heads)), key=lambda j: self.s_heads[j] / self._heads[j].threshold)
        terms, head = self._terms[k], self._heads[k]
        order = sorted(range(len(terms)), key=lambda i: -terms[i])
        out: list[str] = []
        for i in order:
            if terms[i] <= 0 or len(out) >= n:
                break
            c = channel_of(head.features[i])
            if c not in out:
                out.append(c)
        return tuple(out)
