"""The nested / frozen / ship modes of ``python -m tools.experiments prediction`` (files, logs)."""

from __future__ import annotations

import argparse
import logging
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from companion import strict_json
from companion.features.vectors import Flight
from tools._cli import ToolError
from tools.executors import ExecutorSpec, parse_executor
from tools.experiments.nested import protocol
from tools.experiments.nested.folds import Split, outer_splits
from tools.experiments.nested.run import RunConfig, frozen_blocks, select_on_all

_log = logging.getLogger("tools.experiments.prediction")
HEADLINE_KEYS = (
    "wcfl",
    "ncfl",
    "continual_w0",
    "weights",
    "wcfl_variants",
    "wcfl_selected",
    "wcfl_per_fault",
    "mean_baseline",
    "linear_regression",
    "better_model",
    "per_fault",
)


def _wcfl_seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ToolError(f"--wcfl-seeds: not a comma-separated list of integers: {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise ToolError("--wcfl-seeds: need one or more distinct integers")
    return seeds


def _config(
    args: argparse.Namespace, seeds: tuple[int, ...], weights: tuple[float, ...]
) -> RunConfig:
    for name in ("drones", "node_rounds", "folds", "inner_folds"):
        if getattr(args, name) < 1:
            raise ToolError(f"--{name.replace('_', '-')} must be >= 1")
    if args.nodes < 2:
        raise ToolError("--nodes must be >= 2 (node 1 reveals the first leg of a mission)")
    local = args.local_epochs or 20
    epochs = args.epochs or 1000
    if local < 1 or epochs < 1 or args.lr_epochs < 1:
        raise ToolError("--epochs, --local-epochs and --lr-epochs must be >= 1")
    return RunConfig(
        seeds=seeds,
        wcfl_seeds=_wcfl_seeds(args.wcfl_seeds),
        select_seed=seeds[0],
        outer_k=args.folds,
        inner_k=args.inner_folds,
        candidates=tuple(c for c in args.candidates.split(",") if c) if args.candidates else None,
        wcfl=not args.no_wcfl,
        detector=not args.no_detector,
        drones=args.drones,
        nodes=args.nodes,
        pretrain_rounds=max(1, round(epochs / local)),
        local_epochs=local,
        node_rounds=args.node_rounds,
        weights=weights,
        lr_epochs=args.lr_epochs,
    )


def shipped_candidate(model_file: str | None) -> str:
    """The candidate named in a shipped predictor's provenance (``selected``)."""
    from companion.predict.predictor import DEFAULT_MODEL_PATH
    from tools.experiments.nested.ship import read_provenance

    path = Path(model_file) if model_file else DEFAULT_MODEL_PATH
    prov = read_provenance(path)
    name = prov.get("selected")
    if not isinstance(name, str):
        raise ToolError(f"{path}: provenance names no selected configuration (rebuild: --ship)")
    return name


def _children_cpu_s() -> float:
    t = os.times()
    return t.children_user + t.children_system


def executor_of(args: argparse.Namespace) -> ExecutorSpec:
    """``--executor``/``--workers``/``--address`` (defaults: serial in this process)."""
    return parse_executor(
        getattr(args, "executor", "local"),
        getattr(args, "workers", 1),
        getattr(args, "address", None),
    )


def _spread(
    cfg: RunConfig,
    schemes: tuple[tuple[str, tuple[Split, ...]], ...],
    spec: ExecutorSpec,
    threads: int,
    log: Callable[[str], None],
) -> dict[str, dict[str, Any]]:
    """The schemes' blocks, their (fold, part) work items run by ``spec`` (fold_work)."""
    import uuid

    from tools.experiments.nested.fold_work import NestedContext, scheme_results, work_items

    serial = spec.kind == "local" and spec.workers <= 1
    ctx = NestedContext(cfg, schemes, uuid.uuid4().hex, threads if serial else 1)
    n = len(work_items(ctx))
    log(f"{n} work items (outer fold x central/wcfl) on {spec.kind}, {spec.workers} worker(s)")
    return scheme_results(ctx, spec, lambda d, t: log(f"work items done: {d}/{t}"))


def run_nested(
    args: argparse.Namespace,
    seeds: tuple[int, ...],
    weights: tuple[float, ...],
    load: Callable[[str, str, Any], list[Flight]],
    extra: Callable[[Sequence[Flight], Sequence[Flight], argparse.Namespace], dict[str, Any]],
) -> int:
    """Run and write ``OUT/results.json``; see :mod:`tools.experiments.prediction`."""
    import torch

    from companion.features.alfa import LoadReport

    t_wall, t_cpu, t_kids = time.perf_counter(), time.process_time(), _children_cpu_s()
    torch.set_num_threads(max(1, args.threads))
    cfg = _config(args, seeds, weights)
    spec = executor_of(args)
    if args.frozen and not args.test:
        raise ToolError("--frozen needs --test DIR")
    if args.frozen and args.ship:
        raise ToolError("--frozen and --ship do not go together")

    def log(msg: str) -> None:
        _log.info("[%6.1fs] %s", time.perf_counter() - t_wall, msg)

    rep_tr, rep_te = LoadReport(), LoadReport()
    shipped = shipped_candidate(args.model_file) if args.frozen else None
    train = load(args.train, "training", rep_tr)
    test: list[Flight] = load(args.test, "test", rep_te) if args.test else []
    overlap = {f.name for f in train} & {f.name for f in test}
    if overlap:
        raise ToolError(f"flight {sorted(overlap)[0]} is in both --train and --test")
    for w in rep_tr.warnings + rep_te.warnings:
        log(f"warning: {w}")
    for f, why in rep_tr.skipped + rep_te.skipped:
        log(f"skipped {f}: {why}")
    by_scheme: dict[str, dict[str, Any]] = {}
    try:
        if shipped is not None:
            log(f"frozen: training {shipped} on {len(train)} flights, scoring {len(test)}")
            by_scheme["frozen"] = frozen_blocks(train, test, shipped, cfg, log)
            headline, mode = "frozen", "frozen"
        elif test:
            split: tuple[Split, ...] = ((train, test),)
            by_scheme = _spread(cfg, (("split", split),), spec, args.threads, log)
            headline, mode = "split", "split"
        else:
            names = protocol.OUTER_SCHEMES if (args.cv or "both") == "both" else (args.cv,)
            schemes = tuple((s, tuple(outer_splits(train, s, cfg.outer_k))) for s in names)
            log(f"outer schemes {', '.join(names)}: nested evaluation")
            by_scheme = _spread(cfg, schemes, spec, args.threads, log)
            for scheme in names:
                part = Path(args.out) / f"partial_{scheme}.json"  # survives a later failure
                part.parent.mkdir(parents=True, exist_ok=True)
                part.write_text(
                    strict_json.dumps(by_scheme[scheme], indent=2) + "\n", encoding="utf-8"
                )
            headline, mode = names[0], "cross-validation"
    except ValueError as exc:
        raise ToolError(str(exc)) from None
    head = by_scheme[headline]
    results: dict[str, Any] = {"mode": mode, "headline_scheme": headline}
    results.update({k: head[k] for k in HEADLINE_KEYS if k in head})
    results["nested"] = {
        "protocol": protocol.describe(head["candidates"]),
        "wcfl_config": {
            "drones": cfg.drones,
            "nodes": cfg.nodes,
            "pretrain_epochs": cfg.pretrain_rounds * cfg.local_epochs,
            "local_epochs": cfg.local_epochs,
            "node_rounds": cfg.node_rounds,
            "protocol": "legs",
            "model": "mlp",
        },
        "by_scheme": by_scheme,
    }
    if shipped is not None:
        results["nested"]["frozen_configuration"] = shipped
    if args.ship:
        sel = select_on_all(train, cfg)
        log(f"selected on all {len(train)} flights: {sel.winner}")
        from tools.experiments.nested.ship import ship

        results["shipped"] = ship(Path(args.ship), sel, train, results, cfg)
        log(f"wrote {args.ship} and its .md")
        from tools.experiments.calibration import intervals_path_for, ship_intervals

        ipath = intervals_path_for(Path(args.ship))  # the same model's intervals, same command
        iprov = ship_intervals(
            ipath, train, candidate=sel.winner,
            predictor_sha256_16=results["shipped"]["sha256_16"],
        )  # fmt: skip
        results["shipped"]["intervals"] = {"path": str(ipath), **iprov}
        log(f"wrote {ipath} (intervals, method {iprov['method']})")
    results["flights"] = {"train_folder": len(train), "test_folder": len(test)}
    results["data"] = {"train": rep_tr.as_dict(), "test": rep_te.as_dict()}
    results.update(extra(train, test, args))
    results["timing"] = {
        "total_wall_s": round(time.perf_counter() - t_wall, 2),
        "total_cpu_s": round(time.process_time() - t_cpu, 2),
        "children_cpu_s": round(_children_cpu_s() - t_kids, 2),  # local workers (not Ray's)
        "executor": {"kind": spec.kind, "workers": spec.workers, "address": spec.address},
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(strict_json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if not args.no_plots:
        from tools.experiments.nested.plots import plots

        plots(out, results)
    b, lr = results["better_model"], results["linear_regression"]
    mb = results["mean_baseline"]
    msg = (
        f"wrote {out / 'results.json'} ({headline}): better {b['ttf_mae_s']:.2f} +- "
        f"{b['ttf_mae_std_s']:.2f} s vs LR {lr['ttf_mae_s']:.2f} s "
        f"({b['ttf_improvement_over_lr_pct']:+.1f} %), mean {mb['ttf_mae_s']:.2f} s"
    )
    if "wcfl" in results:
        w, n = results["wcfl"], results["ncfl"]
        msg += (
            f"; WCFL w=2 {w['ttf_mae_s']:.2f} +- {w['ttf_mae_std_s']:.2f}"
            f" vs NCFL {n['ttf_mae_s']:.2f} s"
        )
    log(msg)
    print(msg)
    return 0
