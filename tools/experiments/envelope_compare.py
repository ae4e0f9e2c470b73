"""Compare composition runs side by side over seeds (issue 17: the paper profile vs envelopes).

``python -m tools.experiments envelope-compare --run "paper=DIR1,DIR2" --run "phantom3=DIR3"
--out compare.png`` reads each run's ``results.json`` (one per seed; the approaches every
seed's run has), prints per label and approach the mean and the range over the seeds of the
successful and on-time requests and of the mean delivery time, and draws them as grouped bars
with min-max whiskers.

Examples
--------
>>> spread([3.0, 1.0, 2.0])
(2.0, 1.0, 3.0)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from tools._cli import ToolError

HELP = "compare composition runs (results.json per seed) side by side; table + grouped bar plot"

METRICS = (
    ("successful", "successful requests"),
    ("on_time", "on-time requests"),
    ("mean_delivery_s", "mean delivery (successful), s"),
)


def spread(xs: list[float]) -> tuple[float, float, float]:
    """Mean, min and max of ``xs`` (not empty)."""
    return sum(xs) / len(xs), min(xs), max(xs)


def load_runs(specs: list[str]) -> dict[str, list[dict[str, Any]]]:
    """``LABEL=DIR,DIR`` -> per label the ``results.json`` documents; :class:`ToolError` when a
    spec or file is bad."""
    out: dict[str, list[dict[str, Any]]] = {}
    for spec in specs:
        label, sep, dirs = spec.partition("=")
        if not sep or not label.strip() or not dirs.strip():
            raise ToolError(f"--run must be LABEL=DIR[,DIR...], got {spec!r}")
        docs = []
        for d in dirs.split(","):
            p = Path(d.strip()) / "results.json"
            try:
                docs.append(json.loads(p.read_text(encoding="utf-8")))
            except (OSError, ValueError) as exc:
                raise ToolError(f"--run {label}: cannot read {p}: {exc}") from None
        out[label.strip()] = docs
    return out


def table(runs: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per label and approach (those every seed's run has): each metric's (mean, min,
    max) over the seeds."""
    rows = []
    for label, docs in runs.items():
        for a in [a for a in docs[0]["approaches"] if all(a in d["approaches"] for d in docs)]:
            row: dict[str, Any] = {"label": label, "approach": a, "seeds": len(docs)}
            for key, _ in METRICS:
                row[key] = spread([float(d["approaches"][a][key]) for d in docs])
            rows.append(row)
    return rows


def plot(rows: list[dict[str, Any]], out: Path, title: str) -> None:
    """Grouped bars (approach x label) with min-max whiskers, one panel per metric."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(r["label"] for r in rows))
    approaches = list(dict.fromkeys(r["approach"] for r in rows))
    width = 0.8 / max(1, len(labels))
    fig, axes = plt.subplots(1, len(METRICS), figsize=(15, 4.2))
    for ax, (key, name) in zip(axes, METRICS, strict=True):
        for j, label in enumerate(labels):
            mine = {r["approach"]: r[key] for r in rows if r["label"] == label}
            xs = [i + (j - (len(labels) - 1) / 2) * width for i in range(len(approaches))]
            mean = [mine[a][0] for a in approaches]
            lo = [mine[a][0] - mine[a][1] for a in approaches]
            hi = [mine[a][2] - mine[a][0] for a in approaches]
            ax.bar(xs, mean, width, yerr=[lo, hi], capsize=2, label=label)
        ax.set_xticks(range(len(approaches)), approaches, rotation=30, fontsize=8)
        ax.set_title(name, fontsize=10)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line flags."""
    parser.add_argument(
        "--run", action="append", required=True, help="LABEL=DIR[,DIR...] (one DIR per seed)"
    )
    parser.add_argument("--out", type=Path, help="the plot (PNG); none without it")
    parser.add_argument("--title", default="composition runs (mean, whiskers: min-max over seeds)")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``python -m tools.experiments envelope-compare``."""
    runs = load_runs(args.run)
    rows = table(runs)
    print(f"{'label':<14} {'approach':<11} {'seeds':>5} {'successful':>18} {'on_time':>18} "
          f"{'delivery_s':>22}")  # fmt: skip
    for r in rows:
        cells = [f"{m:.1f} [{a:.0f}-{b:.0f}]" for m, a, b in (r[k] for k, _ in METRICS)]
        print(f"{r['label']:<14} {r['approach']:<11} {r['seeds']:>5} {cells[0]:>18} "
              f"{cells[1]:>18} {cells[2]:>22}")  # fmt: skip
    if args.out is not None:
        plot(rows, args.out, args.title)
    return 0
