"""In-sample upper bounds on the detection goal (docs/detection.md, "Ceiling").

``python -m tools.experiments detection-ceiling --data ALFA_PROCESSED`` fits and scores on the
**same** flights (every choice made on the test flights), so every figure is optimistic: a
goal missed here cannot be met by any choice within these features. Three analyses, as
pre-registered:

1. :func:`family_ceiling` -- every round 3-4 candidate (``wide``: feature sets C, P, Y x gate
   x W, one head) fitted on all flights, scored on them at every (c, h);
2. :func:`instant_ceiling` -- one score per row, no persistence, positives the rows within
   ``horizon_s`` after the onset; alarm = first row over a threshold swept over every score,
   flight-level counting with the same horizon (:func:`sweep_threshold`);
3. :func:`single_feature_oracle` -- per failure flight, whether any feature leaves its own
   pre-onset range within ``horizon_s`` of the onset (:func:`leaves_range`).

Examples
--------
>>> import numpy as np
>>> pre = np.array([[0.0, 1.0], [1.0, 2.0]])
>>> leaves_range(pre, np.array([[0.5, 2.5]]))
array([False,  True])
>>> s = sweep_threshold([(0.2, 0.9), (0.5, 0.4), (0.3, None)])
>>> s["best_f1"]["tp"], s["best_f1"]["fp"], s["best_f1"]["threshold"]
(1, 0, 0.5)
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from companion import strict_json
from tools._cli import ToolError

HELP = "in-sample upper bounds on the detection goal (every choice made on the scored flights)"

HORIZON_S = 2.0
MIN_PRECISION = 0.90
GOAL = {"precision": 0.90, "recall": 0.90, "delay_mean_s": 2.0}

FlightMax = tuple[float, float | None]
"""Per flight: (max score before the onset or -inf, max score in the horizon window or None
for a no-failure flight whose only number is the first)."""


def leaves_range(pre: np.ndarray, window: np.ndarray) -> np.ndarray:
    """Per column: does ``window`` (rows x features) go above the max or below the min that
    ``pre`` had (NaN ignored; a column with no finite ``pre`` value or no finite ``window``
    value does not leave)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        lo, hi = np.nanmin(pre, axis=0), np.nanmax(pre, axis=0)
        wlo, whi = np.nanmin(window, axis=0), np.nanmax(window, axis=0)
    ok = np.isfinite(lo) & np.isfinite(wlo)
    left: np.ndarray = ok & ((whi > hi) | (wlo < lo))
    return left


def sweep_threshold(
    flights: Sequence[tuple[float, float | None]], *, min_precision: float = MIN_PRECISION
) -> dict[str, Any]:
    """Flight-level precision/recall of "first row over tau" for every tau.

    ``flights``: ``(a, b)`` per flight -- ``a`` the max score before the onset (the whole
    flight for a no-failure one; ``-inf`` if no row), ``b`` the max score within the horizon
    after the onset (``None``: a no-failure flight). At threshold tau (alarm when score > tau)
    a failure flight is a TP iff ``a <= tau < b``, a FP (and a miss) iff ``a > tau``; a
    no-failure flight is a FP iff ``a > tau``. Returns the best recall with precision >=
    ``min_precision`` and the best F1, each with its counts and threshold.
    """
    taus = sorted({v for a, b in flights for v in (a, b) if v is not None and math.isfinite(v)})
    n_fail = sum(1 for _, b in flights if b is not None)
    best_r: dict[str, Any] | None = None
    best_f: dict[str, Any] | None = None
    for tau in taus:
        tp = sum(1 for a, b in flights if b is not None and a <= tau < b)
        fp = sum(1 for a, _ in flights if a > tau)
        prec = tp / (tp + fp) if tp + fp else math.nan
        rec = tp / n_fail if n_fail else math.nan
        f1 = 2 * tp / (tp + fp + n_fail) if tp + fp + n_fail else math.nan
        row = {"threshold": tau, "tp": tp, "fp": fp, "precision": prec, "recall": rec, "f1": f1}
        if prec >= min_precision and (best_r is None or rec > best_r["recall"]):
            best_r = row
        if not math.isnan(f1) and (best_f is None or f1 > best_f["f1"]):
            best_f = row
    return {"best_recall_at_precision": best_r, "best_f1": best_f, "failure_flights": n_fail}


def _rows(flights: Sequence[Any]) -> list[tuple[Any, np.ndarray, np.ndarray]]:
    from companion.detect.supervised import feature_trace

    out = []
    for f in flights:
        tr = feature_trace(f)
        if tr.t_s.size:
            out.append((f, tr.t_s, tr.x))
    return out


def _fit_scorer(kind: str, z: np.ndarray, y: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    from companion.detect.logit import fit_logistic
    from companion.detect.trees import TreeModel, fit_trees

    pos = y.sum()
    sw = np.where(y > 0, (y.size - pos) / pos, 1.0)
    if kind == "trees":
        trees, base = fit_trees(z, y, sample_weight=sw)
        n = z.shape[1]
        names = _feature_names()[:n]
        model = TreeModel(names, (0.0,) * n, (1.0,) * n, trees, base)
        return model.log_odds_rows_std
    lam = {"logit": 1.0, "logit-weak": 0.01}[kind]
    w, b = fit_logistic(z, y, lam=lam, sample_weight=sw)
    return lambda zz: zz @ w + b


def _feature_names() -> tuple[str, ...]:
    from companion.detect.features import FEATURES

    return FEATURES


SCORERS = ("logit", "logit-weak", "trees")


def instant_ceiling(
    flights: Sequence[Any], *, horizon_s: float = HORIZON_S, kinds: Sequence[str] = SCORERS
) -> dict[str, Any]:
    """Analysis 2: per scorer ``kind``, :func:`sweep_threshold` of an in-sample row scorer on
    all features (module doc), and the mean delay at the best-recall threshold."""
    rows = _rows(flights)
    x = np.vstack([xx for _, _, xx in rows])
    from companion.detect.supervised import standardise

    z_all = standardise(x)[2]
    ys, keep = [], []
    for f, t, _ in rows:
        if f.onset_s is None:
            ys.append(np.zeros(t.size))
            keep.append(np.ones(t.size, dtype=bool))
        else:
            ys.append(((t >= f.onset_s) & (t <= f.onset_s + horizon_s)).astype(float))
            keep.append(t <= f.onset_s + horizon_s)
    y_all = np.concatenate(ys)
    k_all = np.concatenate(keep)
    out: dict[str, Any] = {}
    for kind in kinds:
        score = _fit_scorer(kind, z_all[k_all], y_all[k_all])
        s_all = score(z_all)
        per: list[tuple[float, float | None]] = []
        windows: list[tuple[float, np.ndarray, np.ndarray, float, float]] = []
        i = 0
        for f, t, _ in rows:
            s = s_all[i : i + t.size]
            i += t.size
            if f.onset_s is None:
                per.append((float(s.max()), None))
                continue
            pre = s[t < f.onset_s]
            win = (t >= f.onset_s) & (t <= f.onset_s + horizon_s)
            a = float(pre.max()) if pre.size else -math.inf
            b = float(s[win].max()) if win.any() else -math.inf
            per.append((a, b))
            windows.append((f.onset_s, t[win], s[win], a, b))
        sw = sweep_threshold(per)
        best = sw["best_recall_at_precision"]
        if best is not None:
            tau = best["threshold"]
            ds = [
                float(tw[np.argmax(sc > tau)] - onset)
                for onset, tw, sc, a, b in windows
                if a <= tau < b
            ]
            best["delay_mean_s"] = sum(ds) / len(ds) if ds else math.nan
        out[kind] = sw
    return out


def family_ceiling(flights: Sequence[Any], *, family: str = "wide") -> dict[str, Any]:
    """Analysis 1: every candidate of ``family`` fitted on ``flights`` and scored on them at
    every (c, h); the best recall with precision >= 0.90, and the points meeting the goal."""
    from companion.detect.heads import gate_mask
    from companion.detect.metrics import score_alarms
    from companion.detect.phase import _fit_heads, candidates
    from companion.detect.supervised import C_GRID, H_GRID, feature_trace, first_crossings

    best: dict[str, Any] | None = None
    best_f1: dict[str, Any] | None = None
    meeting: list[dict[str, Any]] = []
    cloud: list[tuple[float, float, float]] = []
    n_points = 0
    for nh, fs, gate, w in candidates(family):
        model = _fit_heads(flights, fs, w, nh)[0]
        if model is None:
            continue
        crossed: list[tuple[float | None, dict[tuple[float, float], float | None] | None]] = []
        for f in flights:
            tr = feature_trace(f)
            if not tr.t_s.size:
                crossed.append((f.onset_s, None))
                continue
            mask = gate_mask(tr.x) if gate else None
            crossed.append((f.onset_s, first_crossings(tr.t_s, model.log_odds_rows(tr.x), mask)))
        for c in C_GRID:
            for h in H_GRID:
                sc = score_alarms([(o, None if cr is None else cr[(c, h)]) for o, cr in crossed])
                n_points += 1
                cloud.append((sc.precision, sc.recall, sc.delay_mean_s))
                row = {"feature_set": fs, "gate": gate, "w_s": w, "c": c, "h": h, **sc.as_dict()}
                ok_p = sc.precision >= MIN_PRECISION
                if ok_p and (
                    best is None
                    or (sc.recall, -sc.delay_mean_s)
                    > (best["recall"], -(best["delay_mean_s"] or math.inf))
                ):
                    best = row
                if not math.isnan(sc.f1) and (best_f1 is None or sc.f1 > best_f1["f1"]):
                    best_f1 = row
                if ok_p and sc.recall >= GOAL["recall"] and sc.delay_mean_s <= GOAL["delay_mean_s"]:
                    meeting.append(row)
    return {
        "points": n_points,
        "best_recall_at_precision": best,
        "best_f1": best_f1,
        "meeting_goal": meeting,
        "cloud": cloud,
    }


def single_feature_oracle(
    flights: Sequence[Any], *, horizon_s: float = HORIZON_S
) -> dict[str, Any]:
    """Analysis 3: per failure flight, the features that leave their own pre-onset range
    within ``horizon_s`` of the onset; the flights where none does, by fault."""
    names = _feature_names()
    per_flight = []
    for f, t, x in _rows(flights):
        if f.onset_s is None:
            continue
        pre = x[t < f.onset_s]
        win = x[(t >= f.onset_s) & (t <= f.onset_s + horizon_s)]
        if not pre.size or not win.size:
            per_flight.append({"flight": f.name, "fault": f.fault, "leaving": None})
            continue
        left = leaves_range(pre, win)
        per_flight.append(
            {
                "flight": f.name,
                "fault": f.fault,
                "leaving": [n for n, v in zip(names, left.tolist(), strict=True) if v],
            }
        )
    none = [p for p in per_flight if p["leaving"] == []]
    by_fault: dict[str, list[int]] = {}
    for p in per_flight:
        by_fault.setdefault(p["fault"], [0, 0])
        by_fault[p["fault"]][0] += 1
        by_fault[p["fault"]][1] += p["leaving"] == []
    return {
        "failure_flights": len(per_flight),
        "none_leaves": len(none),
        "by_fault": {k: {"flights": a, "none_leaves": b} for k, (a, b) in by_fault.items()},
        "flights": per_flight,
    }


MIN_PRE_S = 30.0
"""Pseudo-onsets of :func:`range_control` need this much earlier (post-warm-up) flight."""


def range_control(
    flights: Sequence[Any], *, horizon_s: float = HORIZON_S, min_pre_s: float = MIN_PRE_S
) -> dict[str, Any]:
    """Post-hoc control for analysis 3 (added after it was run; docs/detection.md): the same
    range test at **pseudo-onsets** in healthy flight -- every ``horizon_s`` step of the
    no-failure flights and of the failure flights before their onset, with at least
    ``min_pre_s`` of earlier flight -- and, at the true onsets and at the pseudo-onsets, how
    many features leave their range (median)."""
    healthy_left: list[int] = []
    onset_left: list[int] = []
    for f, t, x in _rows(flights):
        if f.onset_s is not None:
            pre = x[t < f.onset_s]
            win = x[(t >= f.onset_s) & (t <= f.onset_s + horizon_s)]
            if pre.size and win.size:
                onset_left.append(int(leaves_range(pre, win).sum()))
        end = float(t[-1]) if f.onset_s is None else f.onset_s
        p = float(t[0]) + min_pre_s
        while p + horizon_s <= end:
            pre = x[t < p]
            win = x[(t >= p) & (t <= p + horizon_s)]
            if pre.size and win.size:
                healthy_left.append(int(leaves_range(pre, win).sum()))
            p += horizon_s

    def share(v: list[int]) -> float:
        return sum(1 for n in v if n) / len(v) if v else math.nan

    return {
        "post_hoc": True,
        "pseudo_onsets": len(healthy_left),
        "pseudo_share_any_leaves": share(healthy_left),
        "pseudo_median_leaving": float(np.median(healthy_left)) if healthy_left else math.nan,
        "onsets": len(onset_left),
        "onset_share_any_leaves": share(onset_left),
        "onset_median_leaving": float(np.median(onset_left)) if onset_left else math.nan,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options."""
    parser.add_argument(
        "--data", required=True, help="ALFA processed folder (flights.csv + <fault>/*.csv.gz)"
    )
    parser.add_argument("--out", default="out/detection_ceiling", help="output folder")
    parser.add_argument("--no-plots", action="store_true", help="skip OUT/ceiling.png")
    parser.add_argument(
        "--horizon-s",
        type=float,
        default=HORIZON_S,
        help="window after the onset for analyses 2 and 3 (2.0 s, the goal's delay)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the three analyses and write ``OUT/ceiling.json``."""
    from companion.features.alfa import LoadReport, load_processed_folder
    from companion.features.vectors import FeatureError

    if not args.horizon_s > 0:
        raise ToolError("--horizon-s must be positive")
    t0 = time.perf_counter()
    try:
        flights = load_processed_folder(args.data, report=LoadReport())
    except FeatureError as exc:
        raise ToolError(str(exc)) from None
    if len(flights) < 4:
        raise ToolError(f"{args.data}: needs at least 4 usable flights, found {len(flights)}")

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f}s] {msg}", flush=True)

    say(f"{len(flights)} flights; analysis 1 (family ceiling, wide)")
    res: dict[str, Any] = {"flights": len(flights), "horizon_s": args.horizon_s, "goal": GOAL}
    res["family"] = family_ceiling(flights)
    say("analysis 2 (instant ceiling)")
    res["instant"] = instant_ceiling(flights, horizon_s=args.horizon_s)
    say("analysis 3 (single-feature oracle)")
    res["single_feature"] = single_feature_oracle(flights, horizon_s=args.horizon_s)
    say("post-hoc control of analysis 3 (pseudo-onsets in healthy flight)")
    res["range_control"] = range_control(flights, horizon_s=args.horizon_s)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ceiling.json").write_text(strict_json.dumps(res, indent=2))
    for line in summary_lines(res):
        say(line)
    if not args.no_plots:
        say(f"figure {plot(res, out / 'ceiling.png')}")
    say(f"wrote {out / 'ceiling.json'}")
    return 0


def plot(res: dict[str, Any], path: Path) -> Path:
    """Analysis 1's (precision, recall) points coloured by mean delay, analysis 2's best
    points, and the goal's corner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    pts = [(p, r, d) for p, r, d in res["family"]["cloud"] if not (math.isnan(p) or math.isnan(r))]
    if pts:
        sc = ax.scatter(
            [p for p, _, _ in pts],
            [r for _, r, _ in pts],
            c=[min(d, 15.0) if not math.isnan(d) else 15.0 for _, _, d in pts],
            cmap="viridis_r",
            s=10,
            alpha=0.7,
            label="1. rounds 3-4 candidates x (c, h), in-sample",
        )
        fig.colorbar(sc, ax=ax, label="mean delay, s (clipped at 15)")
    for (kind, sw), marker in zip(res["instant"].items(), "sD^", strict=False):
        b = sw["best_recall_at_precision"]
        if b is not None:
            ax.scatter(
                b["precision"],
                b["recall"],
                marker=marker,
                s=60,
                color="tab:red",
                label=f"2. instant {kind}, within {res['horizon_s']:g} s",
            )
    g = res["goal"]
    ax.add_patch(
        Rectangle(
            (g["precision"], g["recall"]),
            1.02 - g["precision"],
            1.02 - g["recall"],
            color="tab:green",
            alpha=0.15,
            label=f"goal (and mean delay <= {g['delay_mean_s']:g} s)",
        )
    )
    ax.scatter(0.882, 0.882, marker="*", s=140, color="k", label="Keipour et al. 2019 (2.02 s)")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("precision (flights)")
    ax.set_ylabel("recall (failure flights)")
    ax.set_title(
        f"Detection ceiling on {res['flights']} ALFA flights (every choice in-sample)", fontsize=9
    )
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _pt(r: dict[str, Any] | None) -> str:
    if r is None:
        return "none with precision >= 0.90"
    d = r.get("delay_mean_s")
    ds = "n/a" if d is None or (isinstance(d, float) and math.isnan(d)) else f"{d:.2f} s"
    return f"P {r['precision']:.3f} R {r['recall']:.3f} delay {ds}"


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The figures the docs quote, one per line."""
    fam = res["family"]
    lines = [
        f"1. family (in-sample, {fam['points']} points): best recall at P>=0.90: "
        f"{_pt(fam['best_recall_at_precision'])}; best F1: {_pt(fam['best_f1'])}; "
        f"points meeting the goal: {len(fam['meeting_goal'])}",
    ]
    for kind, sw in res["instant"].items():
        lines.append(
            f"2. instant {kind} (horizon {res['horizon_s']} s): best recall at P>=0.90: "
            f"{_pt(sw['best_recall_at_precision'])}; best F1: {_pt(sw['best_f1'])}"
        )
    sf = res["single_feature"]
    lines.append(
        f"3. single feature: {sf['none_leaves']} of {sf['failure_flights']} failure flights "
        f"have no feature leaving its pre-onset range within {res['horizon_s']} s "
        + ", ".join(f"{k} {v['none_leaves']}/{v['flights']}" for k, v in sf["by_fault"].items())
    )
    rc = res.get("range_control")
    if rc:
        lines.append(
            f"3'. post-hoc control: some feature leaves its range at "
            f"{rc['pseudo_share_any_leaves']:.1%} of {rc['pseudo_onsets']} healthy pseudo-onsets "
            f"(median {rc['pseudo_median_leaving']:.0f} features) vs "
            f"{rc['onset_share_any_leaves']:.1%} of {rc['onsets']} onsets "
            f"(median {rc['onset_median_leaving']:.0f})"
        )
    return lines
