"""``python -m tools.experiments calibration``: calibrated intervals, coverage on held-out flights.

Nested: for every outer fold (fault-stratified, ``--cv fault``, or leave one flying day out,
``--cv day``) the interval model is fitted inside the outer *training* flights only — inner
folds of the same kind give every training row an out-of-fold prediction, the residuals of which
calibrate :func:`companion.predict.intervals.fit_intervals` — and the point model retrained on
all outer training flights predicts the outer test flights, whose exact labels score the
coverage of the 50 / 80 / 90 % intervals (overall, per fault, per fold, widths, reliability).
Nothing is chosen on the outer test flights. The point model is a function
(:data:`PointFit`, default :func:`shipped_point_model`: the shipped MLP through
``central_training``), so another model family can be swapped in.

``calibration_results(flights, cv=..., seed=...)`` is the JSON block ``results.json
["calibration"]`` of ``tools.experiments prediction`` (wired by the integrator).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT
from companion.features.vectors import Flight
from companion.predict.intervals import DEFAULT_LEVELS, IntervalModel, fit_intervals
from tools._cli import ToolError
from tools.experiments.calibration_metrics import HeldOut, coverage_block, reliability_figure
from tools.experiments.nested import folds

_log = logging.getLogger("tools.experiments.calibration")
HELP = "calibrated TTF/uptime intervals: nested coverage on held-out ALFA flights (+ plot)"

FloatArray = npt.NDArray[np.float64]
Predict = Callable[[Sequence[Flight]], FloatArray]
PointFit = Callable[[Sequence[Flight], int], Predict]
"""``fit(train_flights, seed) -> predict(flights) -> (rows, 2)`` seconds (TTF, uptime), rows of
the flights in order (``History.from_flights``)."""

SHIPPED_EPOCHS = 3000
INNER_FOLDS = 4


def shipped_point_model(epochs: int = SHIPPED_EPOCHS, kind: str = "mlp") -> PointFit:
    """The shipped configuration (``central_training(train, "mlp", epochs=3000)``) as a
    :data:`PointFit`; ``epochs`` lower for speed (tests)."""
    from companion.predict.predictor import History
    from companion.predict.wcfl import central_training

    def fit(train: Sequence[Flight], seed: int) -> Predict:
        model, _ = central_training(train, kind, epochs=epochs, seed=seed)

        def predict(flights: Sequence[Flight]) -> FloatArray:
            return model.predict_history(History.from_flights(flights))

        return predict

    return fit


def fault_folds(flights: Sequence[Flight], k: int) -> list[tuple[list[Flight], list[Flight]]]:
    """Stratified by fault type (the folds of ``tools.experiments prediction``,
    :func:`tools.experiments.nested.folds.fault_folds`), folds without a test or training
    flight left out."""
    return [(tr, te) for tr, te in folds.fault_folds(flights, k) if te and tr]


def day_folds(flights: Sequence[Flight]) -> list[tuple[list[Flight], list[Flight]]]:
    """Leave one day out: one fold per UTC start date, in date order."""
    return folds.day_folds(flights)


def splits(flights: Sequence[Flight], cv: str) -> list[tuple[list[Flight], list[Flight]]]:
    """Outer or inner folds of kind ``cv`` (``fault``: 4 stratified folds; ``day``: one per
    day, falling back to ``fault`` when fewer than 2 days)."""
    if cv == "day":
        out = day_folds(flights)
        if len(out) >= 2:
            return out
    elif cv != "fault":
        raise ToolError(f"--cv must be fault or day, got {cv!r}")
    return fault_folds(flights, INNER_FOLDS)


def _labels(flights: Sequence[Flight]) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    from companion.predict.predictor import History

    h = History.from_flights(flights)
    return h.y, h.kind


def fit_calibrated(
    train: Sequence[Flight],
    fit_point: PointFit,
    *,
    seed: int = 0,
    cv: str = "fault",
    levels: Sequence[float] = DEFAULT_LEVELS,
) -> tuple[Predict, IntervalModel]:
    """Point model on all of ``train`` plus intervals from inner out-of-fold residuals."""
    preds, ys, kinds, groups = [], [], [], []
    for itr, ite in splits(train, cv):
        predict = fit_point(itr, seed)
        preds.append(predict(ite))
        y, k = _labels(ite)
        ys.append(y)
        kinds.append(k)
        groups.append(np.concatenate([np.full(f.t_s.size, f.name, dtype=object) for f in ite]))
    kind = np.vstack(kinds)
    model = fit_intervals(
        np.vstack(preds),
        np.vstack(ys),
        np.concatenate(groups),
        exact=kind == LABEL_EXACT,
        levels=levels,
    )
    return fit_point(train, seed), model


def calibration_results(
    flights: Sequence[Flight],
    *,
    cv: str = "fault",
    seed: int = 0,
    point_model: PointFit | None = None,
    epochs: int = SHIPPED_EPOCHS,
    levels: Sequence[float] = DEFAULT_LEVELS,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Nested coverage of the calibrated intervals on outer test flights (JSON-able).

    Parameters
    ----------
    flights : sequence of Flight
        All flights; each is an outer test flight exactly once.
    cv : {"fault", "day"}
        Outer (and inner) folds: fault-stratified 4-fold, or leave one flying day out.
    seed : int
        Seed of the point model's training.
    point_model : PointFit, optional
        Default: the shipped MLP with ``epochs`` epochs.
    """
    fit_point = point_model or shipped_point_model(epochs)
    outer = splits(flights, cv)
    start = time.process_time()
    parts: dict[str, list[Any]] = {k: [] for k in ("pred", "y", "kind", "fault", "flight", "fold")}
    models: list[IntervalModel] = []
    for i, (tr, te) in enumerate(outer):
        te = sorted(te, key=lambda f: f.name)
        predict, model = fit_calibrated(tr, fit_point, seed=seed, cv=cv, levels=levels)
        models.append(model)
        y, kind = _labels(te)
        parts["pred"].append(predict(te))
        parts["y"].append(y)
        parts["kind"].append(kind)
        parts["fault"].append(
            np.concatenate([np.full(f.t_s.size, f.fault, dtype=object) for f in te])
        )
        parts["flight"].append(
            np.concatenate([np.full(f.t_s.size, f.name, dtype=object) for f in te])
        )
        parts["fold"].append(np.full(y.shape[0], i, dtype=np.int64))
        if progress:
            progress(f"cv {cv} seed {seed}: outer fold {i + 1}/{len(outer)} done")
    h = HeldOut(
        np.vstack(parts["pred"]),
        np.vstack(parts["y"]),
        np.vstack(parts["kind"]),
        np.concatenate(parts["fault"]),
        np.concatenate(parts["flight"]),
        np.concatenate(parts["fold"]),
        tuple(models),
    )
    exact = h.kind == LABEL_EXACT
    mae = [float(np.abs(h.pred[exact[:, j], j] - h.y[exact[:, j], j]).mean()) for j in (0, 1)]
    return {
        "method": models[0].method if models else "",
        "cv": cv,
        "seed": seed,
        "outer_folds": len(outer),
        "inner_folds": "same kind as the outer folds, inside each outer training set",
        "point_model": "shipped MLP" if point_model is None else "custom",
        "epochs": epochs if point_model is None else None,
        "levels": list(levels),
        "test_flights": int(np.unique(h.flight).size),
        "point_ttf_mae_s": round(mae[0], 3),
        "point_uptime_mae_s": round(mae[1], 3),
        "coverage": coverage_block(h, levels),
        "fold_models": [m.to_dict() for m in models],
        "cpu_s": round(time.process_time() - start, 1),
    }


def headline(res: dict[str, Any]) -> dict[str, Any]:
    """The figures one quotes: coverage and mean width per level and target."""
    out: dict[str, Any] = {}
    for name in ("ttf", "uptime"):
        for lv in res["levels"]:
            c = res["coverage"][name][f"{round(100 * lv)}"]
            out[f"{name}_{round(100 * lv)}"] = (c["coverage"], c["mean_width_s"])
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options."""
    parser.add_argument("--data", required=True, help="ALFA processed folder (flights.csv)")
    parser.add_argument(
        "--cv", default="fault,day", help="outer folds: fault, day or both (fault,day)"
    )
    parser.add_argument("--seeds", default="0", help="comma-separated training seeds (0)")
    parser.add_argument(
        "--epochs", type=int, default=SHIPPED_EPOCHS, help="MLP epochs (3000, shipped)"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--out", default="results/calibration", help="output folder")
    parser.add_argument(
        "--fit-out",
        help="also fit intervals on ALL flights (inner folds only) and write them to this JSON "
        "(the composition experiment's --intervals)",
    )


def _ints(text: str, flag: str) -> list[int]:
    try:
        vals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ToolError(f"{flag}: expected comma-separated integers, got {text!r}") from None
    if not vals:
        raise ToolError(f"{flag} is empty")
    return vals


def run(args: argparse.Namespace) -> int:
    """Entry point of ``python -m tools.experiments calibration``."""
    import torch

    from companion.features.alfa import load_processed_folder

    cvs = [c.strip() for c in args.cv.split(",") if c.strip()]
    if not cvs or any(c not in ("fault", "day") for c in cvs):
        raise ToolError(f"--cv must list fault and/or day, got {args.cv!r}")
    seeds = _ints(args.seeds, "--seeds")
    if args.epochs < 1:
        raise ToolError(f"--epochs must be >= 1, got {args.epochs}")
    torch.set_num_threads(max(1, args.threads))
    flights = load_processed_folder(args.data)
    if len(flights) < 4:
        raise ToolError(f"{args.data}: need at least 4 usable flights, found {len(flights)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        _log.info("[%6.1fs] %s", time.perf_counter() - t0, msg)

    if args.fit_out:
        _, model = fit_calibrated(
            flights, shipped_point_model(args.epochs), seed=seeds[0], cv="fault"
        )
        d = model.to_dict()
        d["provenance"] = {
            "command": "python -m tools.experiments calibration "
            "--data ../shared/data/alfa/processed "
            "--fit-out companion/data/intervals_default.json",
            "flights": len(flights),
            "epochs": args.epochs,
            "seed": seeds[0],
            "inner_folds": "fault-stratified 4-fold over all flights",
        }
        Path(args.fit_out).write_text(json.dumps(d, indent=1) + "\n", encoding="utf-8")
        log(f"wrote {args.fit_out}")
    doc: dict[str, Any] = {"data": str(args.data), "seeds": seeds, "epochs": args.epochs}
    for cv in cvs:
        runs = [
            calibration_results(flights, cv=cv, seed=s, epochs=args.epochs, progress=log)
            for s in seeds
        ]
        heads = [headline(r) for r in runs]
        spread = {
            k: {
                "coverage_mean": round(float(np.mean([h[k][0] for h in heads])), 4),
                "coverage_std_over_seeds": round(float(np.std([h[k][0] for h in heads])), 4),
                "mean_width_s": round(float(np.mean([h[k][1] for h in heads])), 2),
            }
            for k in heads[0]
        }
        doc[cv] = {"over_seeds": spread, "per_seed": runs}
        _print(cv, runs, spread)
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    reliability_figure(
        {cv: doc[cv]["per_seed"][0]["coverage"] for cv in cvs},
        out / "reliability.png",
        f"Calibrated intervals on held-out ALFA flights (nested, seed {seeds[0]})",
    )
    log(f"wrote {out}/results.json and reliability.png")
    return 0


def _print(cv: str, runs: Sequence[dict[str, Any]], spread: dict[str, Any]) -> None:
    print(f"cv {cv}: {runs[0]['test_flights']} held-out flights, {len(runs)} seed(s)")
    print(f"  point TTF MAE {np.mean([r['point_ttf_mae_s'] for r in runs]):.2f} s")
    for k, v in spread.items():
        print(
            f"  {k:<10} coverage {v['coverage_mean']:.3f} ± {v['coverage_std_over_seeds']:.3f}"
            f"  mean width {v['mean_width_s']:.1f} s"
        )
