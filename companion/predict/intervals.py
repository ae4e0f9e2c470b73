"""Calibrated intervals for time to failure and uptime around any point predictor (pure numpy).

Method: **cross-conformal residual quantiles, grouped by flight, Mondrian by predicted value.**
The caller supplies *out-of-fold* predictions: every calibration row is predicted by a model
that never saw that row's flight (folds made of whole flights, because the rows of one flight
are not independent). :func:`fit_intervals` stores, per target, the empirical quantiles of the
signed residuals ``truth - prediction`` on a fixed probability grid, separately in bins of the
predicted value (Mondrian conformal prediction: each bin is calibrated on its own rows, so a
prediction of 5 s does not borrow the spread of a prediction of 100 s). An interval of level
``L`` is ``[quantile((1 - L) / 2), quantile((1 + L) / 2)]``: asymmetric where the errors are.

* Time to failure: residuals in seconds, 3 bins at the terciles of the calibration predictions.
* Uptime: residuals on ``log1p`` seconds (errors are multiplicative: the composer's uptime is
  ``battery / (k * rate)``, :func:`companion.core.severity.uptime_after_onset_s`), one bin.
* Censored rows (no-failure flights: time to failure only a lower bound) have no residual and are
  left out of the fit (``exact`` mask); the intervals are therefore conditional on a failure
  coming, which is when the composers receive a forecast. Their coverage on censored rows can
  only be bounded (``tools/experiments/calibration.py``).

Sources: Vovk, Gammerman, Shafer, *Algorithmic Learning in a Random World* (2005), ch. 4
(Mondrian conformal predictors); Vovk (2015) "Cross-conformal predictors", Ann. Math. Artif.
Intell. 74; Barber, Candès, Ramdas, Tibshirani (2021) "Predictive inference with the
jackknife+", Ann. Statist. 49 (K-fold CV+). No finite-sample ``(n + 1)`` correction is applied:
rows within a flight are correlated, so the guarantee would not hold anyway; coverage is
*measured* on held-out flights instead (``docs/calibration.md``).

The model also serves the composers (:mod:`companion.core.compose.risk`):
:meth:`IntervalModel.ttf_quantile_s` and :meth:`IntervalModel.multiplier_quantile` are the
``ForecastSpread`` protocol, and the composition simulator draws true failures with the same two
functions at a uniform random probability, so the composer's Q-quantile and the simulator's
noise are consistent by construction.

Examples
--------
>>> import numpy as np
>>> pred = np.column_stack([np.linspace(0, 100, 200), np.full(200, 20.0)])
>>> truth = pred + np.column_stack([np.tile([-10.0, 10.0], 100), np.zeros(200)])
>>> m = fit_intervals(pred, truth, np.repeat(np.arange(20), 10))
>>> lo, hi = m.interval(np.array([[50.0, 20.0]]), 0.8)
>>> float(lo[0, 0]), float(hi[0, 0])
(40.0, 60.0)
>>> round(m.ttf_quantile_s(3.0, 0.0), 6)  # clipped at 0 s
0.0
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

INTERVALS_FORMAT = 1
GRID: tuple[float, ...] = tuple(round(i / 100.0, 2) for i in range(101))
"""Probability grid on which residual quantiles are stored (0, 0.01, ..., 1)."""
DEFAULT_LEVELS: tuple[float, ...] = (0.5, 0.8, 0.9)
TARGETS = ("ttf", "uptime")
MIN_BIN_FLIGHTS = 3
"""A Mondrian bin calibrated on fewer flights than this is merged into its neighbour."""
DEFAULT_INTERVALS_PATH = Path(__file__).resolve().parent.parent / "data" / "intervals_default.json"
"""Intervals of the shipped predictor (``prior_b5``) on all 36 ALFA flights, written with it by
``tools.experiments prediction --ship`` (or alone: ``tools.experiments calibration --fit-out``);
what the composition experiment's calibrated noise and ``--risk`` and the companion's
``[swarm] risk_q`` use."""


class IntervalError(ValueError):
    """Bad calibration input or a corrupt serialised interval model."""


def weighted_quantiles(
    values: FloatArray, weights: FloatArray, probs: Sequence[float]
) -> FloatArray:
    """Quantiles of ``values`` with non-negative ``weights`` (Hazen positions, linear between).

    Examples
    --------
    >>> weighted_quantiles(np.array([1.0, 2.0, 3.0]), np.ones(3), [0.0, 0.5, 1.0]).tolist()
    [1.0, 2.0, 3.0]
    >>> weighted_quantiles(np.array([0.0, 10.0]), np.array([3.0, 1.0]), [0.5]).tolist()
    [2.5]
    """
    order = np.argsort(values, kind="stable")
    v = values[order]
    w = weights[order]
    total = float(w.sum())
    if v.size == 0 or total <= 0.0:
        raise IntervalError("no calibration rows with positive weight")
    # Hazen plotting positions of the weighted order statistics (mid-points of their weight)
    pos = (np.cumsum(w) - 0.5 * w) / total
    return np.interp(np.asarray(probs, dtype=np.float64), pos, v)


@dataclass(frozen=True)
class TargetIntervals:
    """Residual quantiles of one target: ``edges`` split predictions into bins (interior edges,
    ascending), ``residual_q[b][i]`` is the residual quantile at ``GRID[i]`` in bin ``b``; with
    ``log`` the residuals are on ``log1p`` seconds."""

    name: str
    edges: tuple[float, ...]
    residual_q: tuple[tuple[float, ...], ...]
    log: bool
    n_rows: tuple[int, ...]
    n_flights: tuple[int, ...]

    def _bin(self, pred: FloatArray) -> npt.NDArray[np.int64]:
        return np.searchsorted(np.asarray(self.edges), pred, side="right").astype(np.int64)

    def residual(self, pred: FloatArray, q: float) -> FloatArray:
        """Residual quantile ``q`` for each prediction (its bin's)."""
        if not 0.0 <= q <= 1.0:
            raise IntervalError(f"quantile must be in [0, 1], got {q}")
        table = np.asarray(self.residual_q)
        col = np.array([np.interp(q, GRID, row) for row in table])
        out: FloatArray = col[self._bin(pred)]
        return out

    def quantile(self, pred: FloatArray, q: float) -> FloatArray:
        """Quantile ``q`` of the truth given predictions ``pred`` (seconds, >= 0)."""
        p = np.maximum(np.asarray(pred, dtype=np.float64), 0.0)
        r = self.residual(p, q)
        out: FloatArray = np.expm1(np.log1p(p) + r) if self.log else p + r
        return np.maximum(out, 0.0)


@dataclass(frozen=True)
class IntervalModel:
    """Calibrated intervals for (time to failure, uptime); see the module docstring."""

    ttf: TargetIntervals
    uptime: TargetIntervals
    levels: tuple[float, ...] = DEFAULT_LEVELS
    method: str = "cross-conformal, flight-grouped, Mondrian bins"

    def _targets(self) -> tuple[TargetIntervals, TargetIntervals]:
        return (self.ttf, self.uptime)

    def quantile(self, pred: FloatArray, q: float) -> FloatArray:
        """Quantile ``q`` of (time to failure, uptime) for predictions ``pred`` ((n, 2) or (2,))."""
        p = np.asarray(pred, dtype=np.float64)
        flat = p.reshape(-1, 2)
        out = np.column_stack([t.quantile(flat[:, j], q) for j, t in enumerate(self._targets())])
        res: FloatArray = out.reshape(p.shape)
        return res

    def interval(self, pred: FloatArray, level: float) -> tuple[FloatArray, FloatArray]:
        """Central interval ``(lo, hi)`` of ``level`` (e.g. 0.8) for predictions ``pred``."""
        if not 0.0 < level < 1.0:
            raise IntervalError(f"interval level must be in (0, 1), got {level}")
        return self.quantile(pred, (1.0 - level) / 2.0), self.quantile(pred, (1.0 + level) / 2.0)

    # -- the composers' ForecastSpread protocol ---------------------------------------------------
    def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
        """Quantile ``q`` of the true time to failure given a predicted ``ttf_s``."""
        return float(self.ttf.quantile(np.array([ttf_s]), q)[0])

    def multiplier_quantile(self, multiplier: float, q: float) -> float:
        """The consumption multiplier at the uptime's quantile ``q`` (low q: short uptime, high
        multiplier): ``max(1, k * exp(-r_q))`` with ``r_q`` the uptime's log residual quantile
        (uptime is inversely proportional to the multiplier)."""
        r = float(self.uptime.residual(np.array([0.0]), q)[0]) if self.uptime.log else 0.0
        return max(1.0, multiplier * math.exp(-r))

    # -- serialisation ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what :meth:`Predictor.save` puts into the model file's header)."""
        return {
            "format": INTERVALS_FORMAT,
            "method": self.method,
            "levels": list(self.levels),
            "grid": list(GRID),
            **{
                t.name: {
                    "edges": list(t.edges),
                    "residual_q": [[round(v, 6) for v in row] for row in t.residual_q],
                    "log": t.log,
                    "n_rows": list(t.n_rows),
                    "n_flights": list(t.n_flights),
                }
                for t in self._targets()
            },
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> IntervalModel:
        """Inverse of :meth:`to_dict`; :class:`IntervalError` on anything malformed."""
        try:
            if d.get("format") != INTERVALS_FORMAT:
                raise IntervalError(f"unsupported interval format {d.get('format')!r}")
            if [float(g) for g in d["grid"]] != list(GRID):
                raise IntervalError("interval grid differs from this version's")
            parts = []
            for name in TARGETS:
                t = d[name]
                edges = tuple(float(e) for e in t["edges"])
                table = tuple(tuple(float(v) for v in row) for row in t["residual_q"])
                if len(table) != len(edges) + 1 or any(len(r) != len(GRID) for r in table):
                    raise IntervalError(f"{name}: table shape does not match its bins")
                if any(not all(math.isfinite(v) for v in r) for r in table):
                    raise IntervalError(f"{name}: non-finite residual quantile")
                parts.append(
                    TargetIntervals(
                        name,
                        edges,
                        table,
                        bool(t["log"]),
                        tuple(int(v) for v in t["n_rows"]),
                        tuple(int(v) for v in t["n_flights"]),
                    )
                )
            return cls(parts[0], parts[1], tuple(float(v) for v in d["levels"]), str(d["method"]))
        except IntervalError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise IntervalError(f"malformed interval model ({exc!r})") from None


def _fit_target(
    name: str,
    pred: FloatArray,
    truth: FloatArray,
    groups: npt.NDArray[Any],
    *,
    n_bins: int,
    log: bool,
    weighting: str,
) -> TargetIntervals:
    p = np.maximum(pred, 0.0)
    r = np.log1p(np.maximum(truth, 0.0)) - np.log1p(p) if log else truth - p
    edges: list[float] = []
    if n_bins > 1:
        qs = np.quantile(p, [i / n_bins for i in range(1, n_bins)])
        edges = [float(e) for e in np.unique(qs)]
    while edges:  # merge a bin with too few flights into its neighbour
        b = np.searchsorted(np.asarray(edges), p, side="right")
        counts = [np.unique(groups[b == k]).size for k in range(len(edges) + 1)]
        small = [k for k, c in enumerate(counts) if c < MIN_BIN_FLIGHTS]
        if not small:
            break
        k = small[0]
        edges.pop(min(k, len(edges) - 1))
    b = np.searchsorted(np.asarray(edges), p, side="right")
    tables, n_rows, n_fl = [], [], []
    for k in range(len(edges) + 1):
        sel = b == k
        g = groups[sel]
        if weighting == "flight":
            _, inv, cnt = np.unique(g, return_inverse=True, return_counts=True)
            w = 1.0 / cnt[inv]
        else:
            w = np.ones(int(sel.sum()))
        tables.append(tuple(float(v) for v in weighted_quantiles(r[sel], w, GRID)))
        n_rows.append(int(sel.sum()))
        n_fl.append(int(np.unique(g).size))
    return TargetIntervals(name, tuple(edges), tuple(tables), log, tuple(n_rows), tuple(n_fl))


def fit_intervals(
    pred: FloatArray,
    truth: FloatArray,
    groups: Sequence[Any] | npt.NDArray[Any],
    *,
    exact: npt.NDArray[np.bool_] | None = None,
    levels: Sequence[float] = DEFAULT_LEVELS,
    bins: tuple[int, int] = (3, 1),
    log: tuple[bool, bool] = (False, True),
    weighting: str = "row",
) -> IntervalModel:
    """Fit intervals from out-of-fold predictions.

    Parameters
    ----------
    pred, truth : array (n, 2)
        Out-of-fold predictions and labels (time to failure, uptime), seconds. Every row must
        be predicted by a model that did not train on its flight.
    groups : array (n,)
        Flight of each row (counted per bin; used by ``weighting="flight"``).
    exact : bool array (n, 2), optional
        Which labels are exact (default all); censored / unknown labels are left out.
    levels : sequence of float
        The nominal levels to report (any level can be asked for later).
    bins : (int, int)
        Mondrian bins per target, split at quantiles of the predictions.
    log : (bool, bool)
        Residuals on ``log1p`` seconds per target.
    weighting : {"row", "flight"}
        Each row counts once, or each flight counts once in total.

    Raises
    ------
    IntervalError
        Shapes disagree, a target has no exact row, or a bad option.
    """
    p = np.asarray(pred, dtype=np.float64)
    y = np.asarray(truth, dtype=np.float64)
    g = np.asarray(groups)
    if p.ndim != 2 or p.shape[1] != 2 or y.shape != p.shape or g.shape != (p.shape[0],):
        raise IntervalError(f"pred/truth must be (n, 2) and groups (n,); got {p.shape}, {y.shape}")
    if weighting not in ("row", "flight"):
        raise IntervalError(f"weighting must be 'row' or 'flight', got {weighting!r}")
    if any(not 0.0 < lv < 1.0 for lv in levels):
        raise IntervalError(f"levels must be in (0, 1), got {list(levels)}")
    ok = np.ones(p.shape, dtype=bool) if exact is None else np.asarray(exact, dtype=bool)
    ok = ok & np.isfinite(p) & np.isfinite(y)
    parts = []
    for j, name in enumerate(TARGETS):
        m = ok[:, j]
        if not m.any():
            raise IntervalError(f"no exact {name} label to calibrate on")
        parts.append(
            _fit_target(
                name, p[m, j], y[m, j], g[m], n_bins=bins[j], log=log[j], weighting=weighting
            )
        )
    return IntervalModel(parts[0], parts[1], tuple(float(v) for v in levels))


def intervals_markdown(model: IntervalModel) -> str:
    """A short provenance paragraph for a model's ``.md`` (bins, rows, flights, 80 % widths)."""
    lines = [f"Intervals: {model.method}; levels {', '.join(f'{v:g}' for v in model.levels)}."]
    for t in (model.ttf, model.uptime):
        space = "log1p seconds" if t.log else "seconds"
        r10 = [np.interp(0.1, GRID, row) for row in t.residual_q]
        r90 = [np.interp(0.9, GRID, row) for row in t.residual_q]
        spans = ", ".join(f"[{a:+.1f}, {b:+.1f}]" for a, b in zip(r10, r90, strict=True))
        lines.append(
            f"- {t.name}: residuals in {space}, bin edges {list(t.edges)}, rows {list(t.n_rows)}, "
            f"flights {list(t.n_flights)}, 80 % residual interval per bin {spans}"
        )
    return "\n".join(lines)


def load_intervals(path: str | Path | None = None) -> IntervalModel:
    """An interval model from a JSON file (default :data:`DEFAULT_INTERVALS_PATH`);
    :class:`IntervalError` names the file and the problem in one line."""
    p = Path(path) if path is not None else DEFAULT_INTERVALS_PATH
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise IntervalError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise IntervalError(f"{p}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise IntervalError(f"{p}: not an interval model (expected a JSON object)")
    try:
        return IntervalModel.from_dict(doc)
    except IntervalError as exc:
        raise IntervalError(f"{p}: {exc}") from None
