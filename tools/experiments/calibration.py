"""``python -m tools.experiments calibration``: calibrated intervals, coverage on held-out flights.

Nested: for every outer fold (fault-stratified, ``--cv fault``, or leave one flying day out,
``--cv day``) the interval model is fitted inside the outer *training* flights only — inner
folds of the same kind give every training row an out-of-fold prediction; the interval method
is chosen among the declared ones by the declared rule on those rows only
(:mod:`tools.experiments.calibration_select`) and fitted on them — and the point model retrained
on all outer training flights predicts the outer test flights, whose exact labels score the
coverage of the 50 / 80 / 90 % intervals (overall, per fault, per fold, widths, reliability).
Nothing is chosen on the outer test flights. The point model is a function (:data:`PointFit`,
default :func:`shipped_point_model`: the shipped configuration, ``prior_b5``, through the
nested code's ``fit_predict``), so another model family can be swapped in.
:func:`ship_intervals` writes the shipped ``intervals_default.json`` (``prediction --ship``).

``calibration_results(flights, cv=..., seed=...)`` is the JSON block ``results.json
["calibration"]`` of ``tools.experiments prediction`` (wired by the integrator).
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from companion import strict_json
from companion.features.labels import LABEL_EXACT
from companion.features.vectors import Flight
from companion.predict.intervals import DEFAULT_LEVELS, IntervalModel
from tools._cli import ToolError
from tools.experiments.calibration_metrics import HeldOut, coverage_block, reliability_figure
from tools.experiments.calibration_select import METHODS, MethodChoice, fit_method, select_method
from tools.experiments.nested import folds

_log = logging.getLogger("tools.experiments.calibration")
HELP = "calibrated TTF/uptime intervals: nested coverage on held-out ALFA flights (+ plot)"

FloatArray = npt.NDArray[np.float64]
Predict = Callable[[Sequence[Flight]], FloatArray]
PointFit = Callable[[Sequence[Flight], int], Predict]
"""``fit(train_flights, seed) -> predict(flights) -> (rows, 2)`` seconds (TTF, uptime), rows of
the flights in order (``History.from_flights``)."""

INNER_FOLDS = 4


def shipped_candidate_name(model_file: str | Path | None = None) -> str:
    """The candidate named ``selected`` in the shipped predictor's provenance (``prior_b5``)."""
    from companion.predict.predictor import DEFAULT_MODEL_PATH
    from tools.experiments.nested.ship import read_provenance

    path = Path(model_file) if model_file else DEFAULT_MODEL_PATH
    try:
        name = read_provenance(path).get("selected")
    except ValueError as exc:
        raise ToolError(str(exc)) from None
    if not isinstance(name, str):
        raise ToolError(f"{path}: provenance names no selected configuration (rebuild: --ship)")
    return name


def shipped_point_model(name: str | None = None) -> PointFit:
    """Candidate ``name`` (default: the shipped one, :func:`shipped_candidate_name`) as a
    :data:`PointFit`, fitted and predicted by the nested code's own
    :func:`tools.experiments.nested.candidates.fit_predict` (so exactly the model ``--ship``
    writes is calibrated; an MLP candidate such as ``mlp_h8_e3000`` works too)."""
    from tools.experiments.nested.candidates import by_name, fit_predict
    from tools.experiments.nested.gating import shared_detector

    try:
        cand = by_name(name or shipped_candidate_name())
    except ValueError as exc:
        raise ToolError(str(exc)) from None
    detector = shared_detector() if cand.gated else None
    if cand.gated and detector is None:
        raise ToolError(f"{cand.name} is detector-gated but companion.detect.offline is missing")

    def fit(train: Sequence[Flight], seed: int) -> Predict:
        def predict(flights: Sequence[Flight]) -> FloatArray:
            return fit_predict([cand], train, flights, seed=seed, detector=detector)[cand.name]

        return predict

    return fit


def fault_folds(
    flights: Sequence[Flight], k: int, seed: int | None = None
) -> list[tuple[list[Flight], list[Flight]]]:
    """Stratified by fault type (the folds of ``tools.experiments prediction``,
    :func:`tools.experiments.nested.folds.fault_folds`, shuffled within each fault by ``seed``
    when given), folds without a test or training flight left out."""
    return [(tr, te) for tr, te in folds.fault_folds(flights, k, seed=seed) if te and tr]


def day_folds(flights: Sequence[Flight]) -> list[tuple[list[Flight], list[Flight]]]:
    """Leave one day out: one fold per UTC start date, in date order."""
    return folds.day_folds(flights)


def splits(
    flights: Sequence[Flight], cv: str, seed: int | None = None
) -> list[tuple[list[Flight], list[Flight]]]:
    """Outer or inner folds of kind ``cv`` (``fault``: 4 stratified folds, shuffled by
    ``seed``; ``day``: one per day, falling back to ``fault`` when fewer than 2 days)."""
    if cv == "day":
        out = day_folds(flights)
        if len(out) >= 2:
            return out
    elif cv != "fault":
        raise ToolError(f"--cv must be fault or day, got {cv!r}")
    return fault_folds(flights, INNER_FOLDS, seed)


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
    methods: Sequence[str] = METHODS,
) -> tuple[Predict, IntervalModel, MethodChoice]:
    """Point model on all of ``train`` plus intervals from inner out-of-fold residuals.

    The inner folds are of kind ``cv`` (leave one training day out for ``day``); each is a
    calibration group. The interval method is chosen among ``methods`` by the declared rule
    (:func:`tools.experiments.calibration_select.select_method`) on these rows only, then
    fitted on all of them."""
    preds, ys, kinds, flights, groups = [], [], [], [], []
    for g, (itr, ite) in enumerate(splits(train, cv, seed)):
        predict = fit_point(itr, seed)
        preds.append(predict(ite))
        y, k = _labels(ite)
        ys.append(y)
        kinds.append(k)
        flights.append(np.concatenate([np.full(f.t_s.size, f.name, dtype=object) for f in ite]))
        groups.append(np.full(y.shape[0], g, dtype=np.int64))
    p, yy = np.vstack(preds), np.vstack(ys)
    exact = np.vstack(kinds) == LABEL_EXACT
    fl, grp = np.concatenate(flights), np.concatenate(groups)
    choice = select_method(p, yy, exact, fl, grp, methods)
    model = fit_method(choice.winner, p, yy, exact, fl, grp, levels)
    return fit_point(train, seed), model, choice


def calibration_results(
    flights: Sequence[Flight],
    *,
    cv: str = "fault",
    seed: int = 0,
    point_model: PointFit | None = None,
    point_name: str | None = None,
    levels: Sequence[float] = DEFAULT_LEVELS,
    methods: Sequence[str] = METHODS,
    progress: Callable[[str], None] | None = None,
    outer: Sequence[tuple[Sequence[Flight], Sequence[Flight]]] | None = None,
) -> dict[str, Any]:
    """Nested coverage of the calibrated intervals on outer test flights (JSON-able).

    Parameters
    ----------
    flights : sequence of Flight
        All flights; each is an outer test flight exactly once.
    cv : {"fault", "day"}
        Outer (and inner) folds: fault-stratified 4-fold, or leave one flying day out.
    seed : int
        Seed of the point model's training and, for ``fault``, of the fold shuffle (outer and
        inner folds, :func:`tools.experiments.nested.folds.fault_folds`).
    point_model : PointFit, optional
        Default: :func:`shipped_point_model` of ``point_name`` (default: the shipped
        configuration named in ``predictor_default.npz``'s provenance).
    methods : sequence of str
        The declared interval methods the rule chooses among in every outer training set
        (one method: no choice, e.g. the shipped one in ``--frozen``).
    outer : sequence of (train, test), optional
        Given outer splits instead of ``cv``'s folds (e.g. ``--train`` -> ``--test``); the
        inner folds are then fault-stratified unless ``cv`` is ``day``.
    """
    name = None if point_model is not None else (point_name or shipped_candidate_name())
    fit_point = point_model or shipped_point_model(name)
    folds = (
        splits(flights, cv, seed) if outer is None else [(list(tr), list(te)) for tr, te in outer]
    )
    start = time.process_time()
    parts: dict[str, list[Any]] = {k: [] for k in ("pred", "y", "kind", "fault", "flight", "fold")}
    models: list[IntervalModel] = []
    choices: list[MethodChoice] = []
    for i, (tr, te) in enumerate(folds):
        te = sorted(te, key=lambda f: f.name)
        predict, model, choice = fit_calibrated(
            tr, fit_point, seed=seed, cv=cv, levels=levels, methods=methods
        )
        models.append(model)
        choices.append(choice)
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
            progress(f"cv {cv} seed {seed}: outer fold {i + 1}/{len(folds)}: {choice.winner}")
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
        "method": "chosen per outer fold by the declared rule (tools.experiments."
        "calibration_select): " + ", ".join(c.winner for c in choices),
        "fold_methods": [
            {"winner": c.winner, "inner_loss": c.loss, "groups": c.groups} for c in choices
        ],
        "cv": cv if outer is None else "given split (train -> test)",
        "seed": seed,
        "outer_folds": len(folds),
        "inner_folds": "same kind as the outer folds, inside each outer training set",
        "point_model": name or "custom",
        "epochs": None,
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
            out[f"{name}_{round(100 * lv)}"] = (c["coverage"], c["mean_width_s"], c["fold_std"])
    return out


SHIP_CV = "day"
"""Inner-fold kind of the shipped intervals (the harder shift, docs/calibration.md round 2)."""
SHIP_COMMAND = (
    "python -m tools.experiments prediction --train ../shared/data/alfa/processed "
    "--ship companion/data/predictor_default.npz --out out/nested"
)


def intervals_path_for(predictor_path: Path) -> Path:
    """Where ``--ship FILE`` writes the intervals: ``intervals_default.json`` next to a
    ``predictor_default.npz``, else ``FILE`` with suffix ``.intervals.json``."""
    if predictor_path.name == "predictor_default.npz":
        return predictor_path.with_name("intervals_default.json")
    return predictor_path.with_suffix(".intervals.json")


def ship_intervals(
    path: Path,
    flights: Sequence[Flight],
    *,
    candidate: str,
    seed: int = 0,
    command: str = SHIP_COMMAND,
    predictor_sha256_16: str | None = None,
) -> dict[str, Any]:
    """Fit the intervals of ``candidate`` on all ``flights`` (inner folds of kind
    :data:`SHIP_CV`, method by the declared rule) and write them with provenance to ``path``;
    returns the provenance."""
    _, model, choice = fit_calibrated(
        flights, shipped_point_model(candidate), seed=seed, cv=SHIP_CV
    )
    d = model.to_dict()
    prov: dict[str, Any] = {
        "command": command,
        "point_model": candidate,
        "predictor_sha256_16": predictor_sha256_16,
        "flights": len(flights),
        "seed": seed,
        "inner_folds": f"{SHIP_CV}: leave one flying day out over all flights (calibration groups)",
        "method": choice.winner,
        "inner_loss": choice.loss,
        "rule": "docs/calibration.md, round 2 (tools.experiments.calibration_select)",
        "data": "ALFA processed flights (Keipour et al., IJRR 2021), ../shared/data/README.md",
    }
    d["provenance"] = prov
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(strict_json.dumps(d, indent=1) + "\n", encoding="utf-8")
    return prov


def _default_predictor_sha() -> str:
    """First 16 hex of the shipped predictor file's sha256 (as its provenance ``.md``)."""
    import hashlib

    from companion.predict.predictor import DEFAULT_MODEL_PATH

    return hashlib.sha256(DEFAULT_MODEL_PATH.read_bytes()).hexdigest()[:16]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options."""
    parser.add_argument("--data", required=True, help="ALFA processed folder (flights.csv)")
    parser.add_argument(
        "--cv", default="fault,day", help="outer folds: fault, day or both (fault,day)"
    )
    parser.add_argument(
        "--seeds", default="0,1,2", help="seeds: training and fault-fold shuffles (0,1,2)"
    )
    parser.add_argument(
        "--point",
        help="point model: a declared candidate name (default: the shipped one, from "
        "companion/data/predictor_default.npz's provenance)",
    )
    parser.add_argument(
        "--methods",
        default=",".join(METHODS),
        help=f"interval methods the rule chooses among ({','.join(METHODS)})",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--out", default="results/calibration", help="output folder")
    parser.add_argument(
        "--fit-out",
        help="also fit intervals on ALL flights (inner folds only) and write them to this JSON "
        "(what --ship writes; the composition experiment's --intervals)",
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
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if not methods or any(m not in METHODS for m in methods):
        raise ToolError(f"--methods must list some of {','.join(METHODS)}, got {args.methods!r}")
    point = args.point or shipped_candidate_name()
    shipped_point_model(point)  # a bad name: one line, before any work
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
        prov = ship_intervals(
            Path(args.fit_out),
            flights,
            candidate=point,
            seed=seeds[0],
            command="python -m tools.experiments calibration --data ../shared/data/alfa/processed"
            f" --cv {args.cv} --seeds {args.seeds} --fit-out {args.fit_out}"
            + (f" --point {args.point}" if args.point else ""),
            predictor_sha256_16=None if args.point else _default_predictor_sha(),
        )
        log(f"wrote {args.fit_out} (method {prov['method']})")
    doc: dict[str, Any] = {"data": str(args.data), "seeds": seeds, "point_model": point}
    for cv in cvs:
        runs = [
            calibration_results(
                flights, cv=cv, seed=s, point_name=point, methods=methods, progress=log
            )
            for s in seeds
        ]
        heads = [headline(r) for r in runs]
        spread = {
            k: {
                "coverage_mean": round(float(np.mean([h[k][0] for h in heads])), 4),
                "coverage_std_over_seeds": round(float(np.std([h[k][0] for h in heads])), 4),
                "fold_std_mean": round(float(np.mean([h[k][2] for h in heads])), 4),
                "mean_width_s": round(float(np.mean([h[k][1] for h in heads])), 2),
            }
            for k in heads[0]
        }
        doc[cv] = {"over_seeds": spread, "per_seed": runs}
        _print(cv, runs, spread)
    (out / "results.json").write_text(strict_json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    reliability_figure(
        {cv: doc[cv]["per_seed"][0]["coverage"] for cv in cvs},
        out / "reliability.png",
        f"Calibrated intervals around {point} on held-out ALFA flights (nested, seed {seeds[0]})",
    )
    log(f"wrote {out}/results.json and reliability.png")
    return 0


def _print(cv: str, runs: Sequence[dict[str, Any]], spread: dict[str, Any]) -> None:
    print(f"cv {cv}: {runs[0]['test_flights']} held-out flights, {len(runs)} seed(s)")
    print(f"  point TTF MAE {np.mean([r['point_ttf_mae_s'] for r in runs]):.2f} s")
    for r in runs:
        print(f"  seed {r['seed']}: methods per outer fold {r['method'].split(': ', 1)[-1]}")
    for k, v in spread.items():
        print(
            f"  {k:<10} coverage {v['coverage_mean']:.3f} ± {v['coverage_std_over_seeds']:.3f}"
            f" (seeds), ± {v['fold_std_mean']:.3f} (folds)  mean width {v['mean_width_s']:.1f} s"
        )
