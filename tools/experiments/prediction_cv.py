"""``python -m tools.experiments prediction --unnested``: issue 5's (non-nested) experiments.

Kept for comparison with the issue-5 figures: the models and settings of this run were chosen on
the same flights it scores (see docs/prediction.md); the default ``prediction`` run is the
nested evaluation (:mod:`tools.experiments.prediction`). The paper's prediction experiments on ALFA:

Experiment 1 (paper Fig. "Loss using WCFL Prediction"): WCFL with weight 2 against NCFL, test
loss (mean of time-to-failure and uptime MAE, seconds) against epoch. The held-out flights are
flown as the drones' current missions (``--protocol legs``: consecutive sorties, one per leg
between two nodes; ``within``: one flight cut at the node times) by ``--model`` (``mlp``, the
model the companion ships, or ``linear``, the paper's). Experiment 2 (Fig.
"Accuracy with Different Weights"): WCFL accuracy against epoch for each weight. Also: the
paper's linear regression and the better model trained centrally, the mean baseline, and WCFL
vs NCFL per fault type. Accuracy is the skill over the mean baseline,
``100 x (1 - loss / loss_of_mean_baseline)`` (%).

``--train DIR --test DIR``: one split (the folders are laid out like ALFA ``processed``, each
with its ``flights.csv``; a flight present in both is an error). ``--train DIR`` alone:
``--folds``-fold cross-validation stratified by fault type (``--cv day``: leave one flying day
out), every flight held out exactly once, errors pooled over the folds. Test flights are never
used for training (before they are flown) or for the standardisation statistics.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from companion import strict_json
from tools._cli import ToolError
from tools.experiments.nested import folds

_log = logging.getLogger("tools.experiments.prediction")


def _weights(text: str) -> list[float]:
    try:
        ws = [float(w) for w in text.split(",") if w.strip()]
    except ValueError:
        raise ToolError(f"--weights: not a comma-separated list of numbers: {text!r}") from None
    if not ws or any(w < 1 or not np.isfinite(w) for w in ws):
        raise ToolError("--weights: need one or more weights >= 1")
    return ws


def _fmt_w(w: float) -> str:
    return str(int(w)) if float(w).is_integer() else str(w)


def _folds(flights: Sequence[Any], k: int) -> list[tuple[list[Any], list[Any]]]:
    """Stratified by fault type: within each fault (sorted by name) flight i goes to fold i % k."""
    return folds.fault_folds(flights, k)


def _day_folds(flights: Sequence[Any]) -> list[tuple[list[Any], list[Any]]]:
    """Leave one day out: one fold per UTC start date (``start_utc[:10]``), in date order."""
    return folds.day_folds(flights)


def make_split(source: Path, dest: Path, folds: int) -> tuple[int, int]:
    """Write ``dest/train`` and ``dest/test`` flight folders (symlinks to ``source`` files and a
    filtered ``flights.csv``) holding fold 1 of the stratified split; returns the two sizes."""
    import csv

    from companion.features.alfa import load_processed_folder

    flights = load_processed_folder(source)
    tr, te = _folds(flights, folds)[0]
    index = source / "flights.csv"
    with open(index, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames or [])
        rows = {r["flight"]: r for r in reader}
    for part, chosen in (("train", tr), ("test", te)):
        root = dest / part
        if root.exists():
            raise ToolError(f"{root}: already exists (choose a new --make-split folder)")
        for f in chosen:
            folder = rows[f.name]["folder"]
            (root / folder).mkdir(parents=True, exist_ok=True)
            src = next((source / folder).glob(f"{f.name}.csv*"))
            (root / folder / src.name).symlink_to(src.resolve())
        root.mkdir(parents=True, exist_ok=True)
        with open(root / "flights.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, header)
            w.writeheader()
            w.writerows(rows[f.name] for f in chosen)
    return len(tr), len(te)


def run(args: argparse.Namespace) -> int:
    """Run the experiments and write ``OUT/results.json`` and the figures."""
    import torch

    from companion.features.alfa import LoadReport, load_processed_folder
    from companion.features.labels import LABEL_EXACT, LABEL_LOWER
    from companion.predict.predictor import History, concat, evaluate_predictions
    from companion.predict.wcfl import (
        SimResult,
        WcflConfig,
        central_training,
        mean_baseline,
        ncfl_result,
        pretrain,
        scored_history,
        simulate_wcfl,
        test_loss,
    )

    t_wall, t_cpu = time.perf_counter(), time.process_time()
    if args.make_split:
        if args.folds < 2:
            raise ToolError("--folds must be >= 2")
        n_tr, n_te = make_split(Path(args.train), Path(args.make_split), args.folds)
        _log.info("wrote %s/train (%d flights) and /test (%d flights)", args.make_split, n_tr, n_te)
        return 0
    torch.set_num_threads(max(1, args.threads))
    torch.manual_seed(args.seed)
    weights = _weights(args.weights)
    from tools.experiments.prediction import parse_seeds

    seeds = list(parse_seeds(args.seeds))
    if args.wcfl_weight < 1:
        raise ToolError("--wcfl-weight must be >= 1")
    for name in ("drones", "epochs", "local_epochs", "node_rounds"):
        if getattr(args, name) < 1:
            raise ToolError(f"--{name.replace('_', '-')} must be >= 1")
    if args.nodes < 2:
        raise ToolError("--nodes must be >= 2 (node 1 reveals the first leg of a mission)")
    rounds = max(1, round(args.epochs / args.local_epochs))

    def config(seed: int) -> WcflConfig:
        return WcflConfig(
            drones=args.drones,
            nodes=args.nodes,
            pretrain_rounds=rounds,
            node_rounds=args.node_rounds,
            local_epochs=args.local_epochs,
            kind=args.model,
            seed=seed,
            protocol=args.protocol,
            new_history=args.new_history,
        )

    cfg = config(seeds[0])

    def log(msg: str) -> None:
        _log.info("[%6.1fs] %s", time.perf_counter() - t_wall, msg)

    rep_train, rep_test = LoadReport(), LoadReport()
    train_flights = load_processed_folder(args.train, report=rep_train)
    if not train_flights:
        raise ToolError(f"{args.train}: no usable training flights")
    if args.test:
        test_flights = load_processed_folder(args.test, report=rep_test)
        if not test_flights:
            raise ToolError(f"{args.test}: no usable test flights")
        overlap = {f.name for f in train_flights} & {f.name for f in test_flights}
        if overlap:
            raise ToolError(f"flight {sorted(overlap)[0]} is in both --train and --test")
        splits = [(train_flights, test_flights)]
        mode = "split"
    else:
        if args.cv == "day":
            splits = _day_folds(train_flights)
            if len(splits) < 2:
                raise ToolError(f"{args.train}: --cv day needs flights from two or more days")
        else:
            if args.folds < 2:
                raise ToolError("--folds must be >= 2")
            splits = _folds(train_flights, args.folds)
        mode = "cross-validation"
    for warning in rep_train.warnings + rep_test.warnings:
        log(f"warning: {warning}")
    for f, why in rep_train.skipped + rep_test.skipped:
        log(f"skipped {f}: {why}")

    wkeys = [_fmt_w(w) for w in weights]
    wcfl_key = _fmt_w(args.wcfl_weight)
    all_w = dict(zip(wkeys, weights, strict=True))
    all_w.setdefault(wcfl_key, args.wcfl_weight)
    # sims[key][seed index][fold index]
    sims: dict[str, list[list[SimResult]]] = {
        "ncfl": [[] for _ in seeds],
        "c0": [[] for _ in seeds],
    }
    for k in all_w:
        sims[f"w{k}"] = [[] for _ in seeds]
    tests: list[History] = []
    scored_parts: list[np.ndarray] = []
    faults: list[np.ndarray] = []
    central: dict[str, list[np.ndarray]] = {"mean": [], "linear": [], "mlp": []}
    base_curves: list[float] = []
    round_cpu: list[float] = []
    central_cpu: dict[str, float] = {"linear": 0.0, "mlp": 0.0}
    for i, (tr, te) in enumerate(splits):
        te = sorted(te, key=lambda f: f.name)
        if not any(f.onset_s is not None for f in te):
            log(f"fold {i + 1}: no failure flight among the test flights (only censored rows)")
        test_h = History.from_flights(te)
        tests.append(test_h)
        faults.append(np.concatenate([np.full(f.t_s.size, f.fault, dtype=object) for f in te]))
        score_h = scored_history(te, args.nodes, args.protocol)
        mb = mean_baseline(tr)
        central["mean"].append(mb.predict_history(test_h))
        base_curves.append(test_loss(mb.predict_history(score_h), score_h))
        for kind in ("linear", "mlp"):
            model, cpu = central_training(tr, kind, epochs=args.epochs, seed=args.seed)
            central[kind].append(model.predict_history(test_h))
            central_cpu[kind] += cpu
        log(f"fold {i + 1}/{len(splits)}: {len(tr)} train / {len(te)} test flights, central done")
        for si, seed in enumerate(seeds):
            c = config(seed)
            pre = pretrain(tr, c, score_h)
            round_cpu += pre.local_round_cpu_s
            nc = ncfl_result(pre, te, c)
            sims["ncfl"][si].append(nc)
            if si == 0:
                scored_parts.append(nc.scored)
            # control: the same continual rounds with the new history counted 0 times
            res = simulate_wcfl(pre, te, weight=0.0, cfg=c)
            sims["c0"][si].append(res)
            round_cpu += res.local_round_cpu_s
            for k, w in all_w.items():
                res = simulate_wcfl(pre, te, weight=w, cfg=c)
                sims[f"w{k}"][si].append(res)
                round_cpu += res.local_round_cpu_s
        log(
            f"fold {i + 1}/{len(splits)}: NCFL + WCFL weights {', '.join(all_w)} done "
            f"(seeds {', '.join(map(str, seeds))})"
        )

    pooled = concat(tests)
    scored = np.concatenate(scored_parts)
    pooled_s = _rows(pooled, scored)
    fault_rows = np.concatenate(faults)

    def metrics(preds: list[np.ndarray]) -> dict[str, float]:
        m = evaluate_predictions(np.vstack(preds), pooled)
        return {k: round(v, 4) for k, v in m.items()}

    def sim_preds(key: str, si: int, local: bool = False) -> np.ndarray:
        runs = sims[key][si]
        parts = [
            r.local_predictions if local and r.local_predictions is not None else r.predictions
            for r in runs
        ]
        return np.vstack(parts)

    def seed_metrics(key: str, local: bool = False) -> dict[str, Any]:
        per = [
            evaluate_predictions(sim_preds(key, si, local)[scored], pooled_s)
            for si in range(len(seeds))
        ]
        out: dict[str, Any] = {}
        for name in ("ttf_mae_s", "uptime_mae_s", "ttf_censored_violation_s"):
            vals = np.array([p[name] for p in per])
            out[name] = round(float(vals.mean()), 4)
            out[f"{name.removesuffix('_s')}_std_s"] = round(float(vals.std()), 4)
            out[f"{name}_per_seed"] = [round(float(v), 4) for v in vals]
        out["n_ttf"] = per[0]["n_ttf"]
        out["n_uptime"] = per[0]["n_uptime"]
        return out

    def curve(key: str) -> list[list[float]]:
        runs = [r for per_seed in sims[key] for r in per_seed]
        epochs = [e for e, _ in runs[0].curve]
        losses = np.mean([[loss for _, loss in r.curve] for r in runs], axis=0)
        return [[int(e), round(float(v), 4)] for e, v in zip(epochs, losses, strict=True)]

    base_loss = float(np.mean(base_curves))

    def sim_block(key: str) -> dict[str, Any]:
        block: dict[str, Any] = seed_metrics(key)
        block["curve"] = curve(key)
        block["accuracy_curve"] = [
            [e, round(100.0 * (1.0 - v / base_loss), 3)] for e, v in block["curve"]
        ]
        return block

    results: dict[str, Any] = {
        "mode": mode,
        "folds": len(splits),
        "cv": None if args.test else args.cv,
        "config": {
            "drones": cfg.drones,
            "nodes": cfg.nodes,
            "pretrain_rounds": cfg.pretrain_rounds,
            "node_rounds": cfg.node_rounds,
            "local_epochs": cfg.local_epochs,
            "ncfl_epochs": cfg.pretrain_epochs,
            "wcfl_epochs_per_node": cfg.node_epochs,
            "wcfl_node_learning_rate_epoch_offset": cfg.node_epoch_offset,
            "central_epochs": args.epochs,
            "model": cfg.kind,
            "protocol": cfg.protocol,
            "seeds": seeds,
            "central_seed": args.seed,
            "threads": args.threads,
            "fedavg_samples": "n_old + w * n_new (effective)",
            "new_history": cfg.new_history,
        },
        "flights": {
            "train_folder": len(train_flights),
            "held_out": sum(len(te) for _, te in splits),
        },
        "scoring": {
            "wcfl_ncfl_rows": "every leg of a current mission after the first (protocol "
            "'legs': the 2nd, 3rd, ... sortie; 'within': t > duration / nodes), each predicted "
            "before it is flown; mean over seeds, *_std_s = spread over seeds",
            "central_rows": "all rows of the held-out flights",
            "scored_rows": int(scored.sum()),
            "all_rows": int(scored.size),
        },
    }
    results["wcfl"] = {"weight": all_w[wcfl_key], **sim_block(f"w{wcfl_key}")}
    results["ncfl"] = sim_block("ncfl")
    results["continual_w0"] = sim_block("c0")
    results["wcfl_local"] = {"weight": all_w[wcfl_key], **seed_metrics(f"w{wcfl_key}", True)}
    results["weights"] = {k: sim_block(f"w{k}") for k in wkeys}
    results["mean_baseline"] = metrics(central["mean"])
    results["mean_baseline_scored_rows"] = {
        k: round(v, 4)
        for k, v in evaluate_predictions(np.vstack(central["mean"])[scored], pooled_s).items()
    }
    results["linear_regression"] = metrics(central["linear"])
    better: dict[str, Any] = dict(metrics(central["mlp"]))
    lr_ttf = results["linear_regression"]["ttf_mae_s"]
    better["kind"] = "mlp"
    better["ttf_improvement_over_lr_pct"] = round(100.0 * (1.0 - better["ttf_mae_s"] / lr_ttf), 2)
    mb = results["mean_baseline"]
    better["beats_mean_baseline_both"] = bool(
        better["ttf_mae_s"] < mb["ttf_mae_s"] and better["uptime_mae_s"] < mb["uptime_mae_s"]
    )
    results["better_model"] = better

    per_fault: dict[str, Any] = {}
    for fault in sorted(set(fault_rows.tolist())):
        rows = (fault_rows == fault) & (pooled.kind[:, 0] == LABEL_EXACT) & scored
        n_flights = sum(
            int(np.unique(t.segment[f == fault]).size) for t, f in zip(tests, faults, strict=True)
        )
        entry: dict[str, Any] = {"n_flights": n_flights, "n_rows": int(rows.sum())}
        if rows.any():
            y = pooled.y[rows, 0]

            def ttf(key: str, si: int, rows: np.ndarray = rows, y: np.ndarray = y) -> float:
                return float(np.mean(np.abs(sim_preds(key, si)[rows, 0] - y)))

            w_m = np.array([ttf(f"w{wcfl_key}", si) for si in range(len(seeds))])
            n_m = np.array([ttf("ncfl", si) for si in range(len(seeds))])
            gain = 100.0 * (1.0 - w_m / n_m)
            entry.update(
                wcfl_ttf_mae_s=round(float(w_m.mean()), 4),
                wcfl_ttf_mae_std_s=round(float(w_m.std()), 4),
                ncfl_ttf_mae_s=round(float(n_m.mean()), 4),
                ncfl_ttf_mae_std_s=round(float(n_m.std()), 4),
                wcfl_improvement_pct=round(float(gain.mean()), 2),
                wcfl_improvement_pct_std=round(float(gain.std()), 2),
                continual_w0_ttf_mae_s=round(
                    float(np.mean([ttf("c0", si) for si in range(len(seeds))])), 4
                ),
                weights_ttf_mae_s={
                    k: round(float(np.mean([ttf(f"w{k}", si) for si in range(len(seeds))])), 4)
                    for k in wkeys
                },
            )
        else:
            entry["note"] = "no failure in these flights: time to failure is censored"
        cens = (fault_rows == fault) & (pooled.kind[:, 0] == LABEL_LOWER) & scored
        if cens.any():
            bound = pooled.y[cens, 0]
            for key, name in ((f"w{wcfl_key}", "wcfl"), ("ncfl", "ncfl")):
                entry[f"{name}_ttf_censored_violation_s"] = round(
                    float(
                        np.mean(
                            [
                                np.mean(np.maximum(bound - sim_preds(key, si)[cens, 0], 0.0))
                                for si in range(len(seeds))
                            ]
                        )
                    ),
                    4,
                )
        per_fault[fault] = entry
    results["per_fault"] = per_fault
    per_fold = []
    for i, t in enumerate(tests):
        fold: dict[str, Any] = {"fold": i + 1, "test_flights": int(np.unique(t.segment).size)}
        for key, preds in (
            ("mean_baseline", central["mean"][i]),
            ("linear_regression", central["linear"][i]),
            ("better_model", central["mlp"][i]),
        ):
            m = evaluate_predictions(preds, t)
            fold[key] = {
                "ttf_mae_s": round(m["ttf_mae_s"], 4),
                "uptime_mae_s": round(m["uptime_mae_s"], 4),
            }
        sc = sims["ncfl"][0][i].scored
        t_s = _rows(t, sc)
        for key, name in (("ncfl", "ncfl"), (f"w{wcfl_key}", "wcfl")):
            ms = [
                evaluate_predictions(sims[key][si][i].predictions[sc], t_s)
                for si in range(len(seeds))
            ]
            fold[name] = {
                "ttf_mae_s": round(float(np.mean([m["ttf_mae_s"] for m in ms])), 4),
                "uptime_mae_s": round(float(np.mean([m["uptime_mae_s"] for m in ms])), 4),
            }
        per_fold.append(fold)
    results["per_fold"] = per_fold
    results["timing"] = {
        "local_round_cpu_s_max": round(max(round_cpu), 4) if round_cpu else 0.0,
        "local_round_cpu_s_median": round(float(np.median(round_cpu)), 4) if round_cpu else 0.0,
        "local_rounds": len(round_cpu),
        "central_cpu_s": {k: round(v, 2) for k, v in central_cpu.items()},
        "total_wall_s": round(time.perf_counter() - t_wall, 2),
        "total_cpu_s": round(time.process_time() - t_cpu, 2),
    }
    results["data"] = {"train": rep_train.as_dict(), "test": rep_test.as_dict()}

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(strict_json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if not args.no_plots:
        _plots(out, results, wkeys)
    log(
        f"wrote {out / 'results.json'}: WCFL(w={wcfl_key}) TTF MAE "
        f"{results['wcfl']['ttf_mae_s']:.2f} +- {results['wcfl']['ttf_mae_std_s']:.2f} s vs "
        f"NCFL {results['ncfl']['ttf_mae_s']:.2f} +- {results['ncfl']['ttf_mae_std_s']:.2f} s "
        f"(after node 1); "
        f"LR {lr_ttf:.2f} s, better {better['ttf_mae_s']:.2f} s "
        f"({better['ttf_improvement_over_lr_pct']:+.1f} %), mean {mb['ttf_mae_s']:.2f} s"
    )
    return 0


def _rows(h: Any, rows: np.ndarray) -> Any:
    """The rows ``rows`` (bool mask) of a History."""
    from companion.predict.predictor import History

    return History(h.x[rows], h.t_s[rows], h.segment[rows], h.y[rows], h.kind[rows])


def _zoom(ax: Any, series: list[np.ndarray]) -> None:
    """Y-limits around the curves after the first round (epoch 0 is the untrained model)."""
    vals = np.concatenate([s for s in series if s.size])
    if vals.size:
        lo, hi = float(vals.min()), float(vals.max())
        pad = max(0.05 * (hi - lo), 0.05)
        ax.set_ylim(lo - pad, hi + pad)


def _plots(out: Path, results: dict[str, Any], wkeys: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for key, label in (
        ("wcfl", f"WCFL (w = {_fmt_w(results['wcfl']['weight'])})"),
        ("ncfl", "NCFL"),
    ):
        c = np.array(results[key]["curve"])
        ax.plot(c[:, 0], c[:, 1], label=label)
    _zoom(ax, [np.array(results[k]["curve"])[1:, 1] for k in ("wcfl", "ncfl")])
    ax.set_xlabel("epoch")
    ax.set_ylabel("test loss: MAE (s), mean of TTF and uptime")
    cfg = results["config"]
    ax.set_title(f"Loss using WCFL prediction ({cfg['model']}, '{cfg['protocol']}' missions, ALFA)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "loss.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for k in wkeys:
        c = np.array(results["weights"][k]["accuracy_curve"])
        ax.plot(c[:, 0], c[:, 1], label=f"w = {k}")
    _zoom(ax, [np.array(results["weights"][k]["accuracy_curve"])[1:, 1] for k in wkeys])
    ax.set_xlabel("epoch")
    ax.set_ylabel("accuracy: skill over mean baseline (%)")
    ax.set_title(f"Accuracy with different weights in WCFL ({cfg['model']}, '{cfg['protocol']}')")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "weights.png", dpi=120)
    plt.close(fig)
