"""``python -m tools.bench composer``: per-request composition CPU time of every approach.

All approaches compose the same requests under the same failures in one process and one run
(serial, so the timings are comparable); only the composers' ``next_leg`` calls are timed
(``time.process_time``). Prints p50 / p99 per request and each approach's p50 relative to the
exhaustive baseline's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from companion import strict_json
from companion.cli_common import output
from companion.core.compose import APPROACHES
from tools._cli import ToolError, request_progress
from tools.bench.composer_scale import run_sizes
from tools.experiments.composition import (
    ExperimentConfig,
    add_loss_bound_argument,
    check_loss_bound,
    percentile,
    run_experiment,
)

HELP = "per-request composition time p50/p99 of each approach and its ratio to exhaustive"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line flags."""
    parser.add_argument("--requests", type=int, default=300, help="requests to compose (300)")
    parser.add_argument("--seed", type=int, default=1700, help="seed of requests and failures")
    parser.add_argument("--network", help="skyway network file (default: the embedded one)")
    parser.add_argument("--json", dest="json_out", help="also write the figures to this file")
    parser.add_argument(
        "--sizes",
        help="comma-separated node counts: build a --source network of each size and time the "
        "approaches on it (p50/p99 per size, log-log slope)",
    )
    parser.add_argument(
        "--source",
        choices=("manhattan", "surat", "quanzhou"),
        default="manhattan",
        help="street network of the shared data for --sizes (manhattan)",
    )
    parser.add_argument(
        "--spacing-m",
        type=float,
        default=60.0,
        help="least distance between rooftop nodes for --sizes (60 m: 1,664 nodes fit both cities)",
    )
    parser.add_argument(
        "--approaches",
        help="comma-separated approaches for --sizes (default heuristic,lookahead1,lookahead2,"
        "optimal)",
    )
    parser.add_argument(
        "--cache", help="folder for the --sizes networks (default: a temporary folder)"
    )
    parser.add_argument("--data", help="shared data folder (default ../shared/data)")
    add_loss_bound_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Entry point."""
    if args.requests < 1:
        raise ToolError(f"--requests must be >= 1, got {args.requests}")
    check_loss_bound(args.loss_bound_s)
    if args.sizes:
        if args.network:
            raise ToolError("--sizes builds its networks: leave out --network")
        return run_sizes(args)
    cfg = ExperimentConfig(
        n_requests=args.requests,
        seed=args.seed,
        network=args.network,
        loss_bound_s=args.loss_bound_s,
    )
    start = time.monotonic()
    rows = run_experiment(cfg, workers=1, progress=request_progress("bench composer"))
    figures: dict[str, dict[str, float]] = {}
    for a in APPROACHES:
        xs = [r["exec_ms"] for r in rows if r["approach"] == a and r["outcome"] != "rejected"]
        figures[a] = {"p50_ms": percentile(xs, 50), "p99_ms": percentile(xs, 99)}
    ref = figures["exhaustive"]["p50_ms"]
    output(
        f"composition time per request, {args.requests} requests, one serial run "
        f"({time.monotonic() - start:.0f} s)"
    )
    output(f"{'approach':<11} {'p50_ms':>9} {'p99_ms':>9} {'p50/exh':>9} {'exh/p50':>9}")
    for a, f in figures.items():
        f["ratio_to_exhaustive"] = f["p50_ms"] / ref if ref > 0 else 0.0
        speedup = ref / f["p50_ms"] if f["p50_ms"] > 0 else 0.0
        output(
            f"{a:<11} {f['p50_ms']:>9.3f} {f['p99_ms']:>9.3f} "
            f"{f['ratio_to_exhaustive']:>9.4f} {speedup:>8.0f}x"
        )
    if args.json_out:
        Path(args.json_out).write_text(
            strict_json.dumps({"requests": args.requests, "approaches": figures}, indent=1) + "\n",
            encoding="utf-8",
        )
    return 0
