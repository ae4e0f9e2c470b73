"""Candidate D of round 2 (docs/detection.md): small gradient-boosted trees on the same features.

Depth-2 regression trees on the logistic loss (Friedman 2001, "Greedy function approximation:
a gradient boosting machine"; Newton leaf values and split gains as in Chen & Guestrin 2016,
XGBoost), split points from per-feature quantile bins of the training rows, numpy only.
:class:`TreeModel` has the :class:`~companion.detect.logit.LogitModel` interface the detector
uses (``log_odds``, ``log_odds_rows``, ``allowance``, ``threshold``), so
:class:`~companion.detect.logit.ModelScorer` runs either online.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = rng.normal(size=(500, 2)); y = ((x[:, 0] > 0.3) & (x[:, 1] > -0.5)).astype(float)
>>> trees, base = fit_trees(x, y, rounds=30)
>>> m = TreeModel(("lvl:aspd_error_m_s", "lvl:alt_error_m"), (0.0, 0.0), (1.0, 1.0),
...               trees, base)
>>> acc = ((m.log_odds_rows_std(x) > 0) == (y > 0)).mean()
>>> bool(acc > 0.95)
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from companion.detect.features import FEATURE_INDEX
from companion.features.vectors import FloatArray

Tree = tuple[int, float, int, float, int, float, float, float, float, float]
"""Depth-2 tree ``(f, t, fl, tl, fr, tr, v_ll, v_lr, v_rl, v_rr)``: root ``x[f] <= t``, then
``x[fl] <= tl`` (left) or ``x[fr] <= tr`` (right); leaf values are log-odds increments."""

ROUNDS = 50
LEARNING_RATE = 0.1
BINS = 16
LAM = 1.0
NO_SPLIT = 1e30
"""Threshold of a node that does not split (every finite standardised value goes left; finite
so a model is JSON-able)."""


@dataclass(frozen=True)
class TreeModel:
    """Boosted trees on standardised features (missing = ``center`` = 0 after scaling)."""

    features: tuple[str, ...]
    center: tuple[float, ...]
    scale: tuple[float, ...]
    trees: tuple[Tree, ...]
    bias: float
    allowance: float = 2.0
    threshold: float = 1.0
    label_window_s: float = 10.0
    feature_set: str = ""
    kind: str = "trees"

    def __post_init__(self) -> None:
        n = len(self.features)
        if not n or not (len(self.center) == len(self.scale) == n):
            raise ValueError("tree model: features, center and scale must match")
        if any(f not in FEATURE_INDEX for f in self.features):
            raise ValueError("tree model: unknown features")
        if not self.threshold > 0:
            raise ValueError("tree model: threshold must be positive")

    def _std(self, values: Sequence[float]) -> list[float]:
        out = []
        for name, c, s in zip(self.features, self.center, self.scale, strict=True):
            v = values[FEATURE_INDEX[name]]
            out.append(0.0 if math.isnan(v) else (v - c) / s)
        return out

    def log_odds(self, values: Sequence[float]) -> tuple[float, list[float]]:
        """Log-odds of a full feature vector, and per feature the trees' output by root."""
        z = self._std(values)
        terms = [0.0] * len(self.features)
        total = self.bias
        for f, t, fl, tl, fr, tr, a, b, c, d in self.trees:
            v = (a if z[fl] <= tl else b) if z[f] <= t else (c if z[fr] <= tr else d)
            terms[f] += v
            total += v
        return total, terms

    def log_odds_rows_std(self, z: FloatArray) -> FloatArray:
        """Log-odds of standardised rows."""
        out = np.full(z.shape[0], self.bias)
        for f, t, fl, tl, fr, tr, a, b, c, d in self.trees:
            left = z[:, f] <= t
            out += np.where(left, np.where(z[:, fl] <= tl, a, b), np.where(z[:, fr] <= tr, c, d))
        return out

    def log_odds_rows(self, x_full: FloatArray) -> FloatArray:
        """Vectorised :meth:`log_odds` over rows of full feature vectors (offline)."""
        cols = [FEATURE_INDEX[f] for f in self.features]
        z = (x_full[:, cols] - np.asarray(self.center)) / np.asarray(self.scale)
        return self.log_odds_rows_std(np.where(np.isnan(z), 0.0, z))


def _best_split(
    xb_flat: np.ndarray,
    d: int,
    edges: list[FloatArray],
    g: FloatArray,
    h: FloatArray,
    idx: np.ndarray,
) -> tuple[int, float, float]:
    """(feature, threshold, gain) of the best ``x <= t`` split of rows ``idx``.

    ``xb_flat[i, j] = bin of x[i, j] + j * (BINS + 1)``: one histogram for all features.
    """
    gs, hs = g[idx], h[idx]
    gt, ht = float(gs.sum()), float(hs.sum())
    parent = gt * gt / (ht + LAM)
    cells = xb_flat[idx].ravel()
    size = d * (BINS + 1)
    gb = np.bincount(cells, np.repeat(gs, d), minlength=size).reshape(d, BINS + 1)
    hb = np.bincount(cells, np.repeat(hs, d), minlength=size).reshape(d, BINS + 1)
    gl = np.cumsum(gb, axis=1)[:, :-1]
    hl = np.cumsum(hb, axis=1)[:, :-1]
    gain = gl**2 / (hl + LAM) + (gt - gl) ** 2 / (ht - hl + LAM) - parent
    for j in range(d):  # only real cut points
        gain[j, len(edges[j]) :] = -np.inf
    jj, kk = np.unravel_index(int(np.argmax(gain)), gain.shape)
    j, k = int(jj), int(kk)
    if not gain[j, k] > 0:
        return 0, NO_SPLIT, 0.0
    return j, float(edges[j][k]), float(gain[j, k])


def fit_trees(
    z: FloatArray,
    y: FloatArray,
    *,
    sample_weight: FloatArray | None = None,
    rounds: int = ROUNDS,
    lr: float = LEARNING_RATE,
) -> tuple[tuple[Tree, ...], float]:
    """Boost depth-2 trees on standardised rows ``z`` (no NaN) for labels ``y`` in {0, 1}."""
    n, d = z.shape
    sw = np.ones(n) if sample_weight is None else sample_weight * (n / sample_weight.sum())
    pbar = float(np.clip(np.average(y, weights=sw), 1e-6, 1 - 1e-6))
    base = math.log(pbar / (1 - pbar))
    edges = [np.unique(np.quantile(z[:, j], np.linspace(0, 1, BINS + 1)[1:-1])) for j in range(d)]
    xb = np.stack([np.searchsorted(edges[j], z[:, j], side="left") for j in range(d)], axis=1)
    xb_flat = xb + np.arange(d) * (BINS + 1)
    f_val = np.full(n, base)
    trees: list[Tree] = []
    all_idx = np.arange(n)
    for _ in range(rounds):
        p = 1.0 / (1.0 + np.exp(-f_val))
        g = sw * (p - y)
        h = sw * p * (1 - p)
        f0, t0, _gain = _best_split(xb_flat, d, edges, g, h, all_idx)
        left = z[:, f0] <= t0
        leaves: list[float] = []
        sub: list[tuple[int, float]] = []
        for side in (left, ~left):
            idx = np.flatnonzero(side)
            fj, tj, _ = (
                _best_split(xb_flat, d, edges, g, h, idx) if idx.size else (0, NO_SPLIT, 0.0)
            )
            sub.append((fj, tj))
            lo = side & (z[:, fj] <= tj)
            for part in (lo, side & ~lo):
                leaves.append(-lr * float(g[part].sum()) / (float(h[part].sum()) + LAM))
        v_ll, v_lr, v_rl, v_rr = leaves
        tree: Tree = (f0, t0, sub[0][0], sub[0][1], sub[1][0], sub[1][1], v_ll, v_lr, v_rl, v_rr)
        trees.append(tree)
        f_val += _apply(tree, z)
    return tuple(trees), base


def _apply(tree: Tree, z: FloatArray) -> FloatArray:
    f, t, fl, tl, fr, tr, a, b, c, d = tree
    return np.asarray(
        np.where(z[:, f] <= t, np.where(z[:, fl] <= tl, a, b), np.where(z[:, fr] <= tr, c, d)),
        dtype=np.float64,
    )
