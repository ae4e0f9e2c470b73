"""Cheap numpy model families for the nested candidate set (pure, deterministic).

* :class:`Ridge` — closed-form ridge regression per target on exact labels only, inputs from
  :func:`design` (z-scores + presence mask of the 22 features, optionally the elapsed time and
  5-s differences).
* :class:`ElapsedPrior` — a monotone prior on elapsed time alone: per time bin the median of
  the exact training labels (the MAE-optimal constant), time to failure made non-increasing in
  time by a running minimum.

Examples
--------
>>> import numpy as np
>>> p = ElapsedPrior.fit(np.array([1.0, 2.0, 11.0, 12.0]), np.array([[20.0, 5.0], [19.0, 5.0],
...     [30.0, 7.0], [9.0, 7.0]]), np.zeros((4, 2), dtype=np.int64), bin_s=10.0)
>>> p.predict(np.array([0.5, 15.0, 99.0])).tolist()
[[19.5, 5.0], [19.5, 7.0], [19.5, 7.0]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT
from companion.features.standardise import Standardiser
from companion.features.vectors import Flight

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

ELAPSED_SCALE_S = 100.0
DELTA_LAG_S = 5


def _delta(x: FloatArray, lag: int) -> FloatArray:
    """``x[t] - x[t - lag]`` within one flight (the first ``lag`` rows: difference to row 0)."""
    prev = np.vstack([np.repeat(x[:1], min(lag, x.shape[0]), axis=0), x[:-lag]])[: x.shape[0]]
    out: FloatArray = x - prev
    return out


def design(
    flights: list[Flight], std: Standardiser, *, elapsed: bool, delta: bool, sensors: bool = True
) -> FloatArray:
    """Input rows of ``flights`` (flight order, rows in time order, as ``History.from_flights``).

    ``sensors``: z-scores + mask; ``elapsed``: ``t / 100`` and its square; ``delta``: 5-s
    differences of the z-scores (within each flight, so causal).
    """
    parts: list[FloatArray] = []
    for f in flights:
        z, mask = std.transform(f.x)
        cols: list[FloatArray] = []
        if sensors:
            cols += [z, mask]
        if delta:
            cols.append(_delta(z, DELTA_LAG_S))
        if elapsed:
            e = (f.t_s / ELAPSED_SCALE_S)[:, None]
            cols += [e, e * e]
        parts.append(np.hstack(cols) if cols else np.zeros((f.t_s.size, 0)))
    return np.vstack(parts)


@dataclass(frozen=True, eq=False)
class Ridge:
    """Two independent ridge regressions (time to failure, uptime); intercept not penalised."""

    coef: FloatArray  # (d, 2)
    intercept: FloatArray  # (2,)

    @classmethod
    def fit(cls, x: FloatArray, y: FloatArray, kind: IntArray, *, alpha: float) -> Ridge:
        """Fit each output on its exact-labelled rows (``alpha``: L2 penalty on the sum of
        squares, rows unweighted)."""
        d = x.shape[1]
        coef = np.zeros((d, 2))
        icpt = np.zeros(2)
        for j in range(2):
            rows = kind[:, j] == LABEL_EXACT
            if not rows.any():
                continue
            xs, ys = x[rows], y[rows, j]
            mu, ym = xs.mean(axis=0), ys.mean()
            xc = xs - mu
            a = xc.T @ xc + alpha * np.eye(d)
            coef[:, j] = np.linalg.solve(a, xc.T @ (ys - ym))
            icpt[j] = ym - mu @ coef[:, j]
        return cls(coef, icpt)

    def predict(self, x: FloatArray) -> FloatArray:
        """Predictions (n, 2), seconds, clipped at 0."""
        out: FloatArray = np.maximum(x @ self.coef + self.intercept, 0.0)
        return out


@dataclass(frozen=True, eq=False)
class ElapsedPrior:
    """Per-bin medians of the exact labels against elapsed time; TTF non-increasing."""

    bin_s: float
    table: FloatArray  # (bins, 2)

    @classmethod
    def fit(cls, t_s: FloatArray, y: FloatArray, kind: IntArray, *, bin_s: float) -> ElapsedPrior:
        """Fit on row times ``t_s`` and labels ``y`` / kinds ``kind`` (n, 2)."""
        idx = np.floor((np.maximum(t_s, 0.0) + 1e-6) / bin_s).astype(np.int64)
        n_bins = int(idx.max()) + 1 if idx.size else 1
        table = np.full((n_bins, 2), np.nan)
        for j in range(2):
            exact = kind[:, j] == LABEL_EXACT
            overall = float(np.median(y[exact, j])) if exact.any() else 0.0
            for b in range(n_bins):
                rows = exact & (idx == b)
                if rows.any():
                    table[b, j] = float(np.median(y[rows, j]))
            col = table[:, j]
            # empty bins take the previous bin's value (the first: the overall median)
            for b in range(n_bins):
                if np.isnan(col[b]):
                    col[b] = col[b - 1] if b else overall
            if j == 0:
                table[:, 0] = np.minimum.accumulate(col)
        return cls(bin_s, table)

    def predict(self, t_s: FloatArray) -> FloatArray:
        """Predictions (n, 2) at elapsed times ``t_s`` (beyond the last bin: the last value)."""
        idx = np.clip(
            np.floor((np.maximum(t_s, 0.0) + 1e-6) / self.bin_s).astype(np.int64),
            0,
            self.table.shape[0] - 1,
        )
        out: FloatArray = self.table[idx]
        return out
