"""``python -m tools.experiments prediction``: failure prediction on ALFA, nested evaluation.

Default (issue 15): every figure comes from nested cross-validation. Outer folds: 4-fold
fault-stratified AND leave-one-day-out (``--cv both``, both reported; ``--test DIR``: one outer
split, the folders laid out like ALFA ``processed``). Inside each outer training set a 3-fold
inner CV by flight chooses among the declared candidates (:mod:`tools.experiments.nested`);
the outer test flights are scored once with the inner winner, refitted per seed. NCFL / WCFL
variants run on the same outer folds (scored on the legs after the first), the variant also
chosen by the inner CV. ``results.json`` keeps issue 5's keys (``wcfl``, ``ncfl``,
``weights``, ``mean_baseline``, ``linear_regression``, ``better_model``, ``per_fault``) from the
headline scheme (fault-stratified) and adds ``nested`` (protocol, per scheme, per fold, per
seed, what was selected) and the blocks of :func:`extra_blocks`.

``--frozen --test DIR``: the shipped configuration (``companion/data/predictor_default.npz``
provenance) trained on ``--train``, scored on ``--test``, no choice made on it.
``--ship FILE``: after the nested run, the configuration the inner CV selects on all
``--train`` flights is trained (seed 0) and written to FILE with FILE.md (provenance).
``--unnested``: issue 5's experiment (:mod:`tools.experiments.prediction_cv`), for comparison.

``--executor local|ray [--address HOST:PORT] [--workers N]`` (:mod:`tools.executors`): the
nested and split modes run their work items (one outer fold's inner selection and refits, its
NCFL / WCFL variants: :mod:`tools.experiments.nested.fold_work`) on N local processes or Ray,
with the serial run's results; every worker uses one torch thread (``--threads`` applies when
``--workers 1``). ``--frozen``, ``--ship``, ``--blocks`` and ``--unnested`` stay serial.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.features.vectors import Flight
from tools._cli import ToolError
from tools.executors import add_executor_arguments

_log = logging.getLogger("tools.experiments.prediction")
HELP = (
    "nested evaluation of failure prediction (LR, better model, NCFL/WCFL) on ALFA flights; "
    "--frozen, --ship; writes OUT/results.json + PNGs"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options."""
    a = parser.add_argument
    a("--train", required=True, help="training flights folder (flights.csv)")
    a("--test", help="held-out flights folder; omitted: outer cross-validation")
    a("--frozen", action="store_true", help="with --test: score the shipped configuration")
    a("--model-file", help="--frozen: the shipped .npz whose provenance names the configuration")
    a("--ship", metavar="FILE", help="also write the predictor selected on all --train flights")
    a("--unnested", action="store_true", help="issue 5's non-nested experiment (comparison)")
    a("--folds", type=int, default=4, help="outer fault-stratified folds (4)")
    a("--inner-folds", type=int, default=3, help="inner CV folds (3)")
    a(
        "--cv",
        choices=("fault", "day", "both"),
        help="outer folds (nested: both; --unnested: fault)",
    )
    a("--candidates", help="comma-separated subset of the declared candidates (tests, diagnostics)")
    a("--no-wcfl", action="store_true", help="skip the NCFL / WCFL variants")
    a("--no-detector", action="store_true", help="leave the detector-gated candidates out")
    a("--drones", type=int, default=5, help="simulated drones K (5)")
    a("--weights", default="1,2,3,4,5", help="WCFL weights (w = 2 always included)")
    a("--wcfl-weight", type=float, default=2.0, help="--unnested: weight of 'wcfl' (2)")
    a("--epochs", type=int, help="NCFL pre-training epochs (nested 1000, --unnested 3000)")
    a("--lr-epochs", type=int, default=3000, help="epochs of the paper's LR reference (3000)")
    a("--local-epochs", type=int, help="epochs per FL round (nested 20, --unnested 50)")
    a("--nodes", type=int, default=3, help="legs of a current mission / nodes (3)")
    a("--node-rounds", type=int, default=5, help="WCFL FedAvg rounds at every node (5)")
    a("--protocol", choices=("legs", "within"), default="legs", help="--unnested only")
    a("--model", choices=("mlp", "linear"), default="mlp", help="--unnested only")
    a("--new-history", choices=("all", "exact"), default="all", help="--unnested only")
    a("--seeds", default="0,1,2", help="seeds; figures are mean +- std over them (0,1,2)")
    a("--wcfl-seeds", default="0,1", help="seeds of the NCFL / WCFL simulations (0,1)")
    a("--threads", type=int, default=1, help="torch CPU threads of a serial run (1)")
    a("--seed", type=int, default=0, help="--unnested: seed of the central models (0)")
    a("--out", default="out/prediction", help="output folder")
    a("--no-plots", action="store_true", help="skip the PNG figures")
    a(
        "--blocks",
        default="detection,calibration",
        help="extra results.json blocks (detection,calibration; 'none': skip them): nested "
        "over --train, or with --test chosen on --train and scored on --test (--frozen: the "
        "shipped configurations refitted, no choice)",
    )
    a("--make-split", metavar="DIR", help="only write DIR/train and DIR/test (CV fold 1), exit")
    add_executor_arguments(parser)


def extra_blocks(
    train_flights: Sequence[Flight], test_flights: Sequence[Flight], args: argparse.Namespace
) -> dict[str, Any]:
    """The ``detection`` and ``calibration`` blocks of results.json (``--blocks``).

    * Cross-validation (no ``--test``): each block is its own nested evaluation over the
      ``--train`` flights (settings chosen inside training folds only), with the outer folds
      of ``--cv`` (``both``/unset: fault-stratified):
      :func:`tools.experiments.detection.detection_results` (the online detector against
      Keipour et al.) and :func:`tools.experiments.calibration.calibration_results` (coverage
      of the calibrated intervals around the shipped point model).
    * ``--test`` (split): settings chosen on ``--train`` only (the same choice as in a fold),
      the ``--test`` flights scored once.
    * ``--frozen --test``: the shipped configurations refitted on ``--train`` with no choice
      at all -- the detector's candidate and (c, h) of
      :data:`companion.detect.shipped.SHIPPED_DETECTOR`, the interval method of
      ``companion/data/intervals_default.json`` -- and the ``--test`` flights scored.
    """
    wanted = {b.strip() for b in str(getattr(args, "blocks", "")).split(",") if b.strip()}
    wanted.discard("none")
    unknown = wanted - {"detection", "calibration"}
    if unknown:
        raise ToolError(f"--blocks: unknown block(s) {', '.join(sorted(unknown))}")
    flights = [*train_flights, *test_flights]
    cv = "day" if getattr(args, "cv", None) == "day" else "fault"
    held = [(list(train_flights), list(test_flights))] if test_flights else None
    frozen = bool(getattr(args, "frozen", False)) and held is not None
    if held:
        frozen_tag = " (frozen)" if frozen else ""
        where = f"{len(train_flights)} --train -> {len(test_flights)} --test flights{frozen_tag}"
    else:
        where = f"nested {cv} folds over {len(flights)} flights"
    blocks: dict[str, Any] = {}
    if "detection" in wanted:
        from tools.experiments.detection import detection_results, shipped_detector_refit

        _log.info("detection block: %s", where)
        fit, choice = shipped_detector_refit() if frozen else (None, None)
        blocks["detection"] = detection_results(
            flights, cv=cv, seed=0, outer=held, fit=fit, choice=choice
        )
    if "calibration" in wanted:
        from tools.experiments.calibration import calibration_results, shipped_candidate_name
        from tools.experiments.calibration_select import METHODS

        _log.info("calibration block: %s", where)
        methods = (shipped_interval_method(),) if frozen else METHODS
        point = shipped_candidate_name(getattr(args, "model_file", None)) if frozen else None
        blocks["calibration"] = calibration_results(
            flights, cv=cv, seed=0, outer=held, methods=methods, point_name=point
        )
    return blocks


def shipped_interval_method() -> str:
    """The interval method named in ``companion/data/intervals_default.json``."""
    from companion.predict.intervals import IntervalError, load_intervals

    try:
        return load_intervals().method.split(":", 1)[0].strip()
    except IntervalError as exc:
        raise ToolError(f"cannot read the shipped interval method: {exc}") from None


def parse_seeds(text: str) -> tuple[int, ...]:
    """``--seeds``: distinct integers, comma-separated (one-line ToolError otherwise)."""
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ToolError(f"--seeds: not a comma-separated list of integers: {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise ToolError("--seeds: need one or more distinct integers")
    return tuple(seeds)


def _weights(text: str) -> tuple[float, ...]:
    import math

    try:
        ws = [float(w) for w in text.split(",") if w.strip()]
    except ValueError:
        raise ToolError(f"--weights: not a comma-separated list of numbers: {text!r}") from None
    if not ws or any(not math.isfinite(w) or w < 1 or not w.is_integer() for w in ws):
        raise ToolError("--weights: need one or more whole weights >= 1")
    return tuple(ws)


def _load(folder: str, what: str, report: Any) -> list[Flight]:
    from companion.features.alfa import load_processed_folder

    flights = load_processed_folder(folder, report=report)
    if not flights:
        raise ToolError(f"{folder}: no usable {what} flights")
    return flights


def run(args: argparse.Namespace) -> int:
    """Parse, load, run the chosen mode, write ``OUT/results.json`` (and plots)."""
    if args.make_split or args.unnested:
        from tools.experiments import prediction_cv

        if args.make_split:
            if args.folds < 2:
                raise ToolError("--folds must be >= 2")
            n_tr, n_te = prediction_cv.make_split(
                Path(args.train), Path(args.make_split), args.folds
            )
            _log.info("wrote %s/train (%d) and /test (%d flights)", args.make_split, n_tr, n_te)
            return 0
        args.cv = args.cv or "fault"
        if args.cv == "both":
            raise ToolError("--unnested: --cv fault or day")
        args.epochs = args.epochs or 3000
        args.local_epochs = args.local_epochs or 50
        args.threads = max(args.threads, 1)
        return prediction_cv.run(args)
    from tools.experiments.nested.main import run_nested

    return run_nested(args, parse_seeds(args.seeds), _weights(args.weights), _load, extra_blocks)
