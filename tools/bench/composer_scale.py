"""``python -m tools.bench composer --sizes 104,208,... --source manhattan|quanzhou``: composition
time per request against the network size (issue 16).

For each size a network is built with ``python -m tools.skyway build --source S --nodes N
--min-spacing-m M`` (defaults otherwise) into ``--cache`` (a temporary folder by default; a file
already there is reused, never committed), then every approach composes the same seeded requests
in one serial run (``time.process_time`` around the composers' calls, as the plain bench). It
prints p50 / p99 per approach and size, and the log-log slope of each over the sizes (least
squares of ``log p`` on ``log size``).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion import strict_json
from companion.cli_common import output
from tools._cli import ToolError, request_progress
from tools.experiments.composition import ExperimentConfig, percentile, run_experiment

SCALE_APPROACHES = ("heuristic", "lookahead1", "lookahead2", "optimal")
"""Approaches timed by default with ``--sizes`` (exhaustive takes minutes per request there)."""


def parse_sizes(text: str) -> list[int]:
    """``"104,208"`` -> ``[104, 208]``; :class:`ToolError` on anything else.

    Examples
    --------
    >>> parse_sizes("104, 208")
    [104, 208]
    """
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ToolError(f"--sizes: comma-separated node counts, got {text!r}") from None
    if not sizes or min(sizes) < 2:
        raise ToolError(f"--sizes: node counts >= 2, got {text!r}")
    return sizes


def loglog_slope(sizes: Sequence[float], values: Sequence[float]) -> float:
    """Least-squares slope of ``log(values)`` on ``log(sizes)`` (nan with fewer than 2 points).

    Examples
    --------
    >>> round(loglog_slope([100, 200, 400], [1.0, 4.0, 16.0]), 6)
    2.0
    """
    pts = [(math.log(s), math.log(v)) for s, v in zip(sizes, values, strict=True) if v > 0]
    if len(pts) < 2:
        return math.nan
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx > 0 else math.nan


def network_file(source: str, nodes: int, spacing_m: float, cache: Path, data: str | None) -> Path:
    """The cached network file of ``source`` at ``nodes`` nodes, built when missing."""
    from tools.skyway import main as skyway_main

    path = cache / f"{source}-{nodes}-{spacing_m:g}m.json"
    if path.is_file():
        return path
    argv = ["build", "--source", source, "--nodes", str(nodes), "--min-spacing-m", f"{spacing_m:g}"]
    argv += ["--out", str(path), "-q"] + (["--data", data] if data else [])
    print(f"bench composer: building {path.name}", file=sys.stderr, flush=True)
    with contextlib.redirect_stdout(sys.stderr):
        rc = skyway_main(argv)
    if rc != 0 or not path.is_file():
        raise ToolError(f"could not build the {source} network with {nodes} nodes (see above)")
    return path


def run_sizes(args: argparse.Namespace) -> int:
    """Time the approaches on networks of every size of ``--sizes``."""
    sizes = parse_sizes(args.sizes)
    approaches = tuple(args.approaches.split(",")) if args.approaches else SCALE_APPROACHES
    cache = Path(args.cache) if args.cache else Path(tempfile.gettempdir()) / "failsentient-bench"
    cache.mkdir(parents=True, exist_ok=True)
    figures: dict[str, dict[str, dict[str, float]]] = {a: {} for a in approaches}
    start = time.monotonic()
    for n in sizes:
        path = network_file(args.source, n, args.spacing_m, cache, args.data)
        cfg = ExperimentConfig(
            n_requests=args.requests,
            seed=args.seed,
            network=str(path),
            approaches=approaches,
            loss_bound_s=args.loss_bound_s,
        )
        rows = run_experiment(cfg, workers=1, progress=request_progress(f"bench {n} nodes"))
        for a in approaches:
            xs = [r["exec_ms"] for r in rows if r["approach"] == a and r["outcome"] != "rejected"]
            figures[a][str(n)] = {"p50_ms": percentile(xs, 50), "p99_ms": percentile(xs, 99)}
    output(
        f"composition time per request (CPU ms), {args.source}, {args.spacing_m:g} m spacing, "
        f"{args.requests} requests per size, one serial run ({time.monotonic() - start:.0f} s)"
        + (f", optimal's loss bound {args.loss_bound_s:g} s" if args.loss_bound_s else "")
    )
    output(f"{'approach':<11} {'nodes':>6} {'p50_ms':>9} {'p99_ms':>9}")
    slopes: dict[str, dict[str, float]] = {}
    for a in approaches:
        for n in sizes:
            f = figures[a][str(n)]
            output(f"{a:<11} {n:>6} {f['p50_ms']:>9.2f} {f['p99_ms']:>9.2f}")
        slopes[a] = {
            q: loglog_slope(sizes, [figures[a][str(n)][f"{q}_ms"] for n in sizes])
            for q in ("p50", "p99")
        }
    if len(sizes) >= 2:  # (one size has no slope)
        output(f"{'approach':<11} {'slope p50':>10} {'slope p99':>10}  (log-log over the sizes)")
        for a, s in slopes.items():
            output(f"{a:<11} {s['p50']:>10.2f} {s['p99']:>10.2f}")
    if args.json_out:
        doc: dict[str, Any] = {
            "source": args.source,
            "spacing_m": args.spacing_m,
            "loss_bound_s": args.loss_bound_s,
            "requests": args.requests,
            "sizes": sizes,
            "approaches": figures,
            "loglog_slope": slopes,
        }
        Path(args.json_out).write_text(strict_json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return 0
