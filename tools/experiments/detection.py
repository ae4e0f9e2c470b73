"""``python -m tools.experiments detection``: online fault detection on ALFA, nested evaluation.

The detector (:mod:`companion.detect`) runs causally over each flight's raw-rate samples. Its
settings (channel set, warm-up, time constant, CUSUM allowance and threshold) are chosen by
:func:`companion.detect.offline.fit_detector` on the *training* flights of each outer fold only
and scored once on the fold's test flights; nothing is chosen on a test flight. ``--cv fault``:
``--folds`` folds stratified by fault type, flights shuffled within each fault by the seed
(``--seeds``); ``--cv day``: leave one flying day out. Scores per fault type and pooled
(definitions: :mod:`companion.detect.metrics`), the spread over folds and seeds, side by side with
Keipour, Mousaei & Scherer (ICRA 2019) on ALFA. ``--raw DIR``: also run the detector fitted on
the other processed flights over one flight's *raw* mavros topics (their own rates).
``--test DIR``: no cross-validation -- settings chosen on ``--data`` only, the ``DIR`` flights
scored once; with ``--frozen``, the shipped detector's candidate and (c, h)
(:data:`companion.detect.shipped.SHIPPED_DETECTOR`) refitted on ``--data`` with no choice.

Writes ``OUT/detection.json`` and ``OUT/detection_timelines.png`` (per flight: score, threshold,
onset, alarm). :func:`detection_results` is the JSON block ``results.json["detection"]``.
"""

from __future__ import annotations

import argparse
import logging
import math
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from companion import strict_json
from tools._cli import ToolError
from tools.experiments.nested import folds

_log = logging.getLogger("tools.experiments.detection")
HELP = "online fault detection on ALFA (nested CV): precision, recall, delay vs Keipour et al."

KEIPOUR_2019: dict[str, Any] = {
    "source": "Keipour, Mousaei, Scherer: Automatic real-time anomaly detection for autonomous "
    "aerial vehicles, ICRA 2019 (arXiv:1907.00511), RLS on ALFA flights, 22 flights",
    "precision": 0.8823,
    "recall": 0.8823,
    "accuracy": 0.8636,
    "delay_mean_s": 2.02,
    "delay_max_s": 5.6,
    "per_fault": {
        "engine": {"flights": 7, "delay_mean_s": 2.28, "delay_max_s": 3.37},
        "rudder": {"flights": 3, "delay_mean_s": 0.21, "delay_max_s": 0.25},
        "elevator": {"flights": 2, "delay_mean_s": 0.36, "delay_max_s": 0.36},
        "ailerons": {"flights": 4, "delay_mean_s": 3.31, "delay_max_s": 5.6},
        "rudder_and_aileron": {"flights": 1, "delay_mean_s": 3.48, "delay_max_s": 3.48},
        "no_failure": {"flights": 5},
    },
    "note": "their 22-flight set is not our 36 flights (a different ALFA release); no per-fault "
    "precision/recall was published",
}
GOAL = {"delay_mean_s_max": 2.0, "precision_min": 0.9, "recall_min": 0.9}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options."""
    parser.add_argument(
        "--data", required=True, help="ALFA processed folder (flights.csv + <fault>/*.csv.gz)"
    )
    parser.add_argument(
        "--cv",
        choices=("fault", "day"),
        default="fault",
        help="outer folds: 'fault' = --folds folds stratified by fault type (default); "
        "'day' = leave one flying day out",
    )
    parser.add_argument("--folds", type=int, default=4, help="outer folds with --cv fault (4)")
    parser.add_argument("--seeds", type=int, default=3, help="fold shuffles with --cv fault (3)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (0)")
    parser.add_argument("--raw", help="raw mavros topic folder of one flight (raw_one_flight)")
    parser.add_argument(
        "--test",
        help="held-out flights folder (flights.csv + <fault>/*.csv.gz): chosen on --data only, "
        "scored on these (no cross-validation)",
    )
    parser.add_argument(
        "--frozen",
        action="store_true",
        help="with --test: the shipped detector's candidate and (c, h) refitted on --data, no "
        "choice made",
    )
    parser.add_argument("--out", default="out/detection", help="output folder")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figure")
    parser.add_argument(
        "--family",
        choices=("cusum", "logit", "boost", "select", "phase", "heads", "wide", "range"),
        default="phase",
        help="detector family: 'cusum' = round 1's per-flight z-score CUSUM; "
        "'logit' = round 2's supervised cross-flight logistic model; 'boost' = logistic and "
        "boosted-tree candidates; 'select' = the family (cusum or logit) chosen inside the "
        "training folds; 'phase' = round 3 run 1 (phase features, commanded-descent gate, "
        "W 2-10 s); 'heads' = round 3 run 2 (+ engine/surface one-vs-rest heads); 'wide' = "
        "round 4 (phase + feature set Y with the yaw error); 'range' = round 5 (the number of "
        "features out of the flight's own range) (docs/detection.md)",
    )
    parser.add_argument(
        "--fit-all",
        action="store_true",
        help="print the settings fit_detector chooses on ALL flights of --data (the shipped "
        "companion/detect/shipped.py) and exit",
    )


def fault_folds(flights: Sequence[Any], k: int, seed: int) -> list[tuple[list[Any], list[Any]]]:
    """Stratified by fault type: within each fault (shuffled by ``seed``) flight i -> fold i % k
    (:func:`tools.experiments.nested.folds.fault_folds`).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> fl = [NS(name=str(i), fault="a" if i < 4 else "b") for i in range(6)]
    >>> [len(te) for _, te in fault_folds(fl, 2, 0)]
    [3, 3]
    """
    return folds.fault_folds(flights, k, seed=seed)


def day_folds(flights: Sequence[Any]) -> list[tuple[list[Any], list[Any]]]:
    """Leave one day out: one fold per UTC start date (``start_utc[:10]``), in date order."""
    return folds.day_folds(flights)


def _spread(values: Sequence[float]) -> dict[str, float | None]:
    xs = [v for v in values if v is not None and not math.isnan(v)]
    if not xs:
        return {"mean": None, "sd": None, "min": None, "max": None, "n": 0}
    return {
        "mean": statistics.fmean(xs),
        "sd": statistics.stdev(xs) if len(xs) > 1 else 0.0,
        "min": min(xs),
        "max": max(xs),
        "n": len(xs),
    }


def detection_results(
    flights: Sequence[Any],
    *,
    cv: str = "fault",
    seed: int = 0,
    folds: int = 4,
    seeds: int = 3,
    family: str = "phase",
    progress: Callable[[str], None] | None = None,
    outer: Sequence[tuple[Sequence[Any], Sequence[Any]]] | None = None,
    fit: Callable[[Sequence[Any], int], Any] | None = None,
    choice: str | None = None,
) -> dict[str, Any]:
    """Nested evaluation of the online detector (JSON-able; ``results.json["detection"]``).

    Parameters
    ----------
    flights : sequence of Flight
        ALFA flights (with ``samples``: raw-rate rows; else the 1-s vectors are used at 1 Hz).
    cv : {"fault", "day"}
        Outer folds: fault-stratified ``folds`` folds (``seeds`` shuffles from ``seed``) or
        leave one day out (one arrangement; ``seeds`` ignored).
    family : str
        :data:`companion.detect.offline.FAMILIES`: round 1's per-flight CUSUM grid, round 2's
        supervised models or round 3's (``phase``: the shipped family, the default;
        :func:`companion.detect.offline.fit_detector`; docs/detection.md).
    outer : sequence of (train, test), optional
        Given outer splits instead of ``cv``'s folds (one arrangement, seed ``seed``): e.g. a
        held-out ``--test`` folder scored by settings chosen on ``--train`` only.
    fit : callable ``(train flights, seed) -> DetectorConfig``, optional
        Instead of ``fit_detector(train, family=family)``: e.g. the shipped configuration
        refitted with no choice (the prediction experiment's ``--frozen``); ``choice``
        then describes it in ``protocol``.
    """
    from companion.detect.metrics import score_alarms
    from companion.detect.offline import (
        CHANNEL_SETS,
        FAMILIES,
        H_GRID,
        K_GRID,
        STAT_GRID,
        alarm_time_s,
        crossing_table,
        fit_detector,
        fit_from_crossings,
    )
    from companion.detect.supervised import feature_trace

    if cv not in ("fault", "day"):
        raise ValueError(f"cv must be 'fault' or 'day', not {cv!r}")
    say = progress or (lambda msg: None)
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, not {family!r}")
    for i, f in enumerate(flights):  # per-flight tables: no information crosses flights
        if family in ("cusum", "select"):
            crossing_table(f)
        if family != "cusum":
            feature_trace(f)
        if (i + 1) % 6 == 0 or i + 1 == len(flights):
            say(f"detector statistics {i + 1}/{len(flights)} flights")
    arrangements: list[tuple[int, list[tuple[list[Any], list[Any]]]]]
    if outer is not None:
        arrangements = [(seed, [(list(tr), list(te)) for tr, te in outer])]
    elif cv == "day":
        arrangements = [(seed, day_folds(flights))]
    else:
        arrangements = [(s, fault_folds(flights, folds, s)) for s in range(seed, seed + seeds)]
    fold_rows: list[dict[str, Any]] = []
    per_seed: list[dict[str, Any]] = []
    per_flight: list[dict[str, Any]] = []
    pooled_by_fault: dict[str, list[tuple[float | None, float | None]]] = {}
    for s, splits in arrangements:
        pairs_seed: list[tuple[float | None, float | None]] = []
        for k, (train, test) in enumerate(splits):
            if not test or not train:
                continue
            if fit is not None:
                cfg = fit(train, s)
            elif family == "cusum":
                cfg = fit_from_crossings(train, [crossing_table(f) for f in train])
            else:
                cfg = fit_detector(train, seed=s, family=family)
            pairs = []
            for f in test:
                alarm = alarm_time_s(f, cfg)
                pairs.append((f.onset_s, alarm))
                pooled_by_fault.setdefault(f.fault, []).append((f.onset_s, alarm))
                per_flight.append(
                    {
                        "seed": s,
                        "fold": k,
                        "flight": f.name,
                        "fault": f.fault,
                        "onset_s": f.onset_s,
                        "alarm_s": alarm,
                    }
                )
            pairs_seed.extend(pairs)
            sc = score_alarms(pairs)
            fold_rows.append(
                {
                    "seed": s,
                    "fold": k,
                    "n_train": len(train),
                    "n_test": len(test),
                    "config": _cfg_dict(cfg),
                    "scores": sc.as_dict(),
                }
            )
            say(f"seed {s} fold {k}: P {sc.precision:.2f} R {sc.recall:.2f}")
        per_seed.append({"seed": s, "scores": score_alarms(pairs_seed).as_dict()})
    all_pairs = [p for v in pooled_by_fault.values() for p in v]
    overall = score_alarms(all_pairs).as_dict()
    keys = ("precision", "recall", "f1", "delay_mean_s", "delay_p90_s")
    spread_folds = {k: _spread([r["scores"][k] for r in fold_rows]) for k in keys}
    spread_seeds = {k: _spread([r["scores"][k] for r in per_seed]) for k in keys}
    met = (
        overall["precision"] is not None
        and overall["recall"] is not None
        and overall["delay_mean_s"] is not None
        and overall["precision"] >= GOAL["precision_min"]
        and overall["recall"] >= GOAL["recall_min"]
        and overall["delay_mean_s"] <= GOAL["delay_mean_s_max"]
    )
    return {
        "protocol": {
            "cv": cv if outer is None else "given split (train -> test)",
            "folds": len(arrangements[0][1]),
            "seeds": [s for s, _ in arrangements],
            "family": family,
            "choice": choice
            if choice is not None
            else "fit_detector on each outer fold's training flights only (grid: "
            f"{len(CHANNEL_SETS)} channel sets x {len(STAT_GRID)} (warm-up, tau) x "
            f"{len(K_GRID)} k x {len(H_GRID)} h; objective F1 - 0.02 x mean delay s)"
            if family == "cusum"
            else f"fit_detector(family={family!r}) on each outer fold's training flights only: "
            "3 inner fault-stratified folds choose heads (1; 2 with 'heads') x feature set C/P x "
            "commanded-descent gate x label window W x per-head c x h by round 2's rule; refit"
            " ('wide', round 4: feature sets C/P/Y, Y = P + yaw-error level/RMS/z)"
            if family in ("phase", "heads", "wide")
            else f"fit_detector(family={family!r}) on each outer fold's training flights only: "
            "3 inner fault-stratified folds choose model kind x feature set A/B/C x label "
            "window W x "
            "allowance c x threshold h by the pre-registered rule (precision >= 0.90, then "
            "max recall - 0.02 x delay; else max F1 - 0.02 x delay); refit on the fold",
            "definitions": "flight level: TP = first alarm at/after the onset; FP = an alarm "
            "before the onset (also a miss) or in a no-failure flight; precision TP/(TP+FP), "
            "recall TP/failure flights; delay = first alarm - onset (TP only)",
            "pooled": "overall/per_fault pool every test flight of every seed",
        },
        "overall": overall,
        "per_fault": {k: score_alarms(v).as_dict() for k, v in sorted(pooled_by_fault.items())},
        "spread_over_folds": spread_folds,
        "spread_over_seeds": spread_seeds,
        "per_seed": per_seed,
        "folds": fold_rows,
        "per_flight": per_flight,
        "keipour_2019": KEIPOUR_2019,
        "goal": {**GOAL, "met": met},
    }


def _cfg_dict(cfg: Any) -> dict[str, Any]:
    from dataclasses import asdict

    d = asdict(cfg)
    d["channels"] = list(cfg.channels)
    d["hints"] = {c: h for c, h in cfg.hints}
    if cfg.model is not None and cfg.model.kind == "heads":
        d["model"] = {k: _lists(v) for k, v in d["model"].items() if k != "heads"}
        d["model"]["heads"] = [
            {k: _lists(v) for k, v in asdict(h).items()} for h in cfg.model.heads
        ]
    elif cfg.model is not None:
        d["model"] = {k: _lists(v) for k, v in d["model"].items()}
    return d


def _lists(v: Any) -> Any:
    return [_lists(x) for x in v] if isinstance(v, tuple) else v


def _tup(v: Any) -> Any:
    return tuple(_tup(x) for x in v) if isinstance(v, list) else v


def _cfg_from_dict(c: dict[str, Any]) -> Any:
    from companion.detect.core import DetectorConfig
    from companion.detect.logit import LogitModel
    from companion.detect.trees import TreeModel

    c = dict(c)
    c["channels"] = tuple(c["channels"])
    c["hints"] = tuple(c["hints"].items())
    if c.get("model") is not None and c["model"].get("kind") == "heads":
        from companion.detect.heads import HeadsModel

        hm: dict[str, Any] = {k: _tup(v) for k, v in c["model"].items() if k != "heads"}
        heads = tuple(LogitModel(**{k: _tup(v) for k, v in h.items()}) for h in c["model"]["heads"])
        c["model"] = HeadsModel(heads=heads, **hm)
    elif c.get("model") is not None:
        m: dict[str, Any] = {k: _tup(v) for k, v in c["model"].items()}
        if m.get("kind") == "range":
            from companion.detect.novelty import RangeModel

            c["model"] = RangeModel(**m)
        else:
            c["model"] = TreeModel(**m) if m.get("kind") == "trees" else LogitModel(**m)
    return DetectorConfig(**c)


def raw_flight_check(
    raw_dir: Path, flights: Sequence[Any], *, family: str = "phase"
) -> dict[str, Any]:
    """Fit on the processed flights other than the raw one; run on its raw topics and rows."""
    from companion.detect.offline import alarm_time_s, fit_detector
    from companion.features.alfa import load_raw_flight
    from companion.features.vectors import FeatureError

    try:
        raw = load_raw_flight(raw_dir)
    except FeatureError as exc:
        raise ToolError(str(exc)) from None
    name = raw.name
    train = [f for f in flights if f.name != name]
    cfg = fit_detector(train, family=family)
    same = [f for f in flights if f.name == name]
    alarm_raw = alarm_time_s(raw, cfg)
    alarm_proc = alarm_time_s(same[0], cfg) if same else None
    series = raw.samples
    rates = {}
    if series is not None:
        rates = {c: round(series.rate_hz(c), 2) for c in cfg.channels if c in series.channels}
    return {
        "flight": name,
        "onset_s": raw.onset_s,
        "alarm_raw_s": alarm_raw,
        "delay_raw_s": None
        if alarm_raw is None or raw.onset_s is None
        else alarm_raw - raw.onset_s,
        "onset_processed_s": same[0].onset_s if same else None,
        "alarm_processed_s": alarm_proc,
        "delay_processed_s": None
        if alarm_proc is None or not same or same[0].onset_s is None
        else alarm_proc - same[0].onset_s,
        "channel_rates_hz": rates,
        "config": _cfg_dict(cfg),
        "n_train": len(train),
    }


def _plot(out: Path, flights: Sequence[Any], res: dict[str, Any]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from companion.detect.offline import score_timeline

    first_seed = res["protocol"]["seeds"][0]
    cfg_of = {r["fold"]: r["config"] for r in res["folds"] if r["seed"] == first_seed}
    row_of = {r["flight"]: r for r in res["per_flight"] if r["seed"] == first_seed}
    fl = sorted(flights, key=lambda f: (f.fault, f.name))
    n = len(fl)
    cols = 4
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(16, 2.0 * rows), squeeze=False)
    for ax, f in zip(axes.ravel(), fl, strict=False):
        r = row_of.get(f.name)
        if r is None:
            continue
        cfg = _cfg_from_dict(cfg_of[r["fold"]])
        t, s = score_timeline(f, cfg)
        ax.plot(t, s, lw=0.7, color="tab:blue")
        h = cfg.h_z_s if cfg.model is None else cfg.model.threshold
        ax.axhline(h, color="tab:gray", ls="--", lw=0.8)
        if f.onset_s is not None:
            ax.axvline(f.onset_s, color="tab:red", lw=1.0)
        if r["alarm_s"] is not None:
            ax.axvline(r["alarm_s"], color="tab:green", lw=1.0, ls=":")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_title(f"{f.fault}: {f.name[8:30]}", fontsize=7)
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(
        f"detector ({res['protocol']['family']}) score S (blue), threshold (grey), onset "
        "(red), first alarm "
        f"(green); outer-fold settings, seed {first_seed}",
        fontsize=9,
    )
    fig.tight_layout()
    p = out / "detection_timelines.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the nested evaluation and write ``OUT/detection.json`` (+ the timeline figure)."""
    from companion.features.alfa import LoadReport, load_processed_folder
    from companion.features.vectors import FeatureError

    t0 = time.perf_counter()
    if args.folds < 2:
        raise ToolError("--folds must be >= 2")
    if args.seeds < 1:
        raise ToolError("--seeds must be >= 1")
    rep = LoadReport()
    try:
        flights = load_processed_folder(args.data, report=rep)
    except FeatureError as exc:
        raise ToolError(str(exc)) from None
    if len(flights) < 4:
        raise ToolError(f"{args.data}: needs at least 4 usable flights, found {len(flights)}")
    if args.frozen and not args.test:
        raise ToolError("--frozen needs --test DIR")
    test: list[Any] = []
    if args.test:
        try:
            test = load_processed_folder(args.test, report=rep)
        except FeatureError as exc:
            raise ToolError(str(exc)) from None
        if not test:
            raise ToolError(f"{args.test}: no usable flights")
        both = {f.name for f in flights} & {f.name for f in test}
        if both:
            raise ToolError(f"flight {sorted(both)[0]} is in both --data and --test")
    if args.fit_all:
        from companion.detect.offline import fit_detector

        print(repr(fit_detector(flights, seed=args.seed, family=args.family)))
        return 0

    def say(msg: str) -> None:
        _log.info("[%6.1fs] %s", time.perf_counter() - t0, msg)

    fit, choice = shipped_detector_refit() if args.frozen else (None, None)
    res = detection_results(
        [*flights, *test],
        cv=args.cv,
        seed=args.seed,
        folds=args.folds,
        seeds=args.seeds,
        family=args.family,
        progress=say,
        outer=[(flights, test)] if test else None,
        fit=fit,
        choice=choice,
    )
    if args.raw:
        say("raw-topic flight")
        res["raw_flight"] = raw_flight_check(Path(args.raw), flights, family=args.family)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "detection.json").write_text(strict_json.dumps(res, indent=2))
    if not args.no_plots:
        say(f"figure {_plot(out, test or flights, res)}")
    o = res["overall"]
    say(
        f"wrote {out / 'detection.json'}: precision {_r(o['precision'])} recall "
        f"{_r(o['recall'])} delay mean {_s(o['delay_mean_s'])} p90 {_s(o['delay_p90_s'])} "
        f"(Keipour et al. 2019: 0.882 / 0.882 / 2.02 s)"
    )
    return 0


def shipped_detector_refit() -> tuple[Callable[[Sequence[Any], int], Any], str]:
    """``(fit, description)``: the shipped detector's candidate and (c, h), refitted on the
    flights given, no choice made (:data:`companion.detect.shipped.SHIPPED_DETECTOR`)."""
    from companion.detect.logit import LogitModel
    from companion.detect.phase import build_config
    from companion.detect.shipped import SHIPPED_DETECTOR

    m = SHIPPED_DETECTOR.model
    if not isinstance(m, LogitModel):
        raise ToolError("the shipped detector is not a single logistic model; cannot refit it")
    params = ((m.allowance, m.threshold),)

    def fit(train: Sequence[Any], seed: int) -> Any:
        return build_config(train, 1, m.feature_set, m.gate, m.label_window_s, params)

    return fit, (
        f"frozen: the shipped candidate (feature set {m.feature_set}, gate {m.gate}, W "
        f"{m.label_window_s} s, c {m.allowance}, h {m.threshold}) refitted on the training "
        "flights, no choice"
    )


def _r(v: float | None) -> str:
    """A rate for the log line (``n/a``: undefined, e.g. precision with no alarm)."""
    return "n/a" if v is None else f"{v:.3f}"


def _s(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f} s"
