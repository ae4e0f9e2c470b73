"""Coverage metrics of calibrated intervals on held-out rows (pure numpy) and the reliability plot.

Used by :mod:`tools.experiments.calibration`. Rows are the 1-s vectors of outer test flights;
coverage is measured on *exact* labels, censored time-to-failure rows (no-failure flights) are
only bounded: an interval whose upper end lies below the known lower bound certainly misses,
one whose lower end lies at or below it has a certainly valid lower end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT, LABEL_LOWER
from companion.predict.intervals import TARGETS, IntervalModel

FloatArray = npt.NDArray[np.float64]

RELIABILITY_LEVELS: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
"""Nominal central-interval levels of the reliability diagram."""
LOWER_QUANTILES: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5)
"""Risk levels Q of the one-sided check the composer relies on: P(truth >= quantile Q) = 1 - Q."""


@dataclass(frozen=True, eq=False)
class HeldOut:
    """Outer-test rows of one evaluation: predictions, labels, kinds and row metadata."""

    pred: FloatArray
    y: FloatArray
    kind: npt.NDArray[np.int64]
    fault: npt.NDArray[Any]
    flight: npt.NDArray[Any]
    fold: npt.NDArray[np.int64]
    model: tuple[IntervalModel, ...]
    """The interval model of each fold (index = ``fold``)."""

    def quantile(self, q: float) -> FloatArray:
        """Each row's quantile ``q`` under its own fold's interval model."""
        out = np.zeros_like(self.pred)
        for k, m in enumerate(self.model):
            sel = self.fold == k
            if sel.any():
                out[sel] = m.quantile(self.pred[sel], q)
        return out


def _cov(h: HeldOut, level: float, j: int, rows: npt.NDArray[np.bool_]) -> dict[str, Any]:
    lo, hi = h.quantile((1 - level) / 2)[:, j], h.quantile((1 + level) / 2)[:, j]
    sel = rows & (h.kind[:, j] == LABEL_EXACT)
    inside = (h.y[sel, j] >= lo[sel]) & (h.y[sel, j] <= hi[sel])
    if not sel.any():
        return {"n_rows": 0, "coverage": None, "mean_width_s": None}
    fl = h.flight[sel]
    per_flight = [float(inside[fl == f].mean()) for f in np.unique(fl)]
    return {
        "n_rows": int(sel.sum()),
        "n_flights": len(per_flight),
        "coverage": round(float(inside.mean()), 4),
        "flight_mean_coverage": round(float(np.mean(per_flight)), 4),
        "mean_width_s": round(float((hi[sel] - lo[sel]).mean()), 3),
        "median_width_s": round(float(np.median(hi[sel] - lo[sel])), 3),
    }


def coverage_block(h: HeldOut, levels: Sequence[float]) -> dict[str, Any]:
    """Coverage overall, per fault, per fold (with mean and std over folds), reliability and the
    censored-row bounds, for both targets."""
    every = np.ones(h.pred.shape[0], dtype=bool)
    out: dict[str, Any] = {}
    for j, name in enumerate(TARGETS):
        t: dict[str, Any] = {}
        for lv in levels:
            key = f"{round(100 * lv)}"
            per_fold = [_cov(h, lv, j, h.fold == k) for k in range(len(h.model))]
            covs = [c["coverage"] for c in per_fold if c["coverage"] is not None]
            t[key] = {
                **_cov(h, lv, j, every),
                "per_fault": {
                    str(f): _cov(h, lv, j, h.fault == f) for f in sorted(set(h.fault.tolist()))
                },
                "per_fold": [c["coverage"] for c in per_fold],
                "fold_mean": round(float(np.mean(covs)), 4) if covs else None,
                "fold_std": round(float(np.std(covs)), 4) if covs else None,
            }
        t["reliability"] = [[lv, _cov(h, lv, j, every)["coverage"]] for lv in RELIABILITY_LEVELS]
        exact = h.kind[:, j] == LABEL_EXACT
        t["lower_quantile"] = (
            [
                [q, round(float((h.y[exact, j] >= h.quantile(q)[exact, j]).mean()), 4)]
                for q in LOWER_QUANTILES
            ]
            if exact.any()
            else []
        )
        out[name] = t
    out["ttf"]["censored"] = censored_block(h, levels)
    return out


def censored_block(h: HeldOut, levels: Sequence[float]) -> dict[str, Any]:
    """Bounds on censored time-to-failure rows (truth only known to be >= the label)."""
    cen = h.kind[:, 0] == LABEL_LOWER
    res: dict[str, Any] = {"n_rows": int(cen.sum())}
    if not cen.any():
        return res
    bound = h.y[cen, 0]
    for lv in levels:
        lo = h.quantile((1 - lv) / 2)[cen, 0]
        hi = h.quantile((1 + lv) / 2)[cen, 0]
        res[f"{round(100 * lv)}"] = {
            "certain_miss": round(float((hi < bound).mean()), 4),
            "lower_end_certainly_valid": round(float((lo <= bound).mean()), 4),
        }
    res["lower_quantile_certainly_safe"] = [
        [q, round(float((h.quantile(q)[cen, 0] <= bound).mean()), 4)] for q in LOWER_QUANTILES
    ]
    return res


def reliability_figure(blocks: dict[str, dict[str, Any]], path: Path, title: str) -> Path:
    """Nominal vs empirical coverage (central intervals, left; one-sided lower quantiles,
    right) for each evaluation in ``blocks`` (e.g. ``{"fault": ..., "day": ...}``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for ax in axes:
        ax.plot([0, 1], [0, 1], color="#888888", lw=1, ls="--", label="ideal")
    marks = {"ttf": "o", "uptime": "s"}
    for cv, block in blocks.items():
        for name in TARGETS:
            rel = [(a, b) for a, b in block[name]["reliability"] if b is not None]
            axes[0].plot(*zip(*rel, strict=True), marker=marks[name], label=f"{name}, cv {cv}")
            low = [(1 - q, c) for q, c in block[name]["lower_quantile"]]
            if low:
                axes[1].plot(*zip(*low, strict=True), marker=marks[name], label=f"{name}, cv {cv}")
    axes[0].axhspan(0.75, 0.85, xmin=0.75, xmax=0.85, color="#ccebc5", alpha=0.8)
    axes[0].set_xlabel("nominal coverage of the central interval")
    axes[0].set_ylabel("empirical coverage (held-out flights)")
    axes[0].set_title("Central intervals", fontsize=10)
    axes[1].set_xlabel("nominal P(truth >= quantile Q) = 1 - Q")
    axes[1].set_ylabel("empirical")
    axes[1].set_title("Pessimistic quantiles (what --risk Q plans with)", fontsize=10)
    for ax in axes:
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
