"""The ``--risk`` sweep of ``tools.experiments composition``: outcomes per approach against Q.

``results.json["risk_sweep"][Q][approach]`` holds the same per-approach block as
``results.json["approaches"]`` (on time, early, late, failed, ...) for the requests flown at
risk level ``Q`` (the top-level ``approaches`` block is the first Q of the sweep). The figure
``risk_sweep.png`` draws on time, early, late and failed against Q, one line per approach.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

SWEEP_KEYS: tuple[str, ...] = ("on_time", "early", "late", "failed")


def risk_sweep(rows: Sequence[dict[str, Any]], cfg: Any) -> dict[str, Any]:
    """Per risk level (key ``f"{q:g}"``), :func:`summarise`'s per-approach block."""
    from tools.experiments.composition import summarise

    return {
        f"{q:g}": summarise([r for r in rows if r.get("risk_q") == q], cfg)["approaches"]
        for q in cfg.risk
    }


def sweep_figure(summary: dict[str, Any], path: Path) -> Path:
    """On time / early / late / failed against Q, one line per approach (baseline left out:
    it has no failures to plan against)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweep = summary["risk_sweep"]
    qs = sorted(sweep, key=float)
    approaches = [a for a in next(iter(sweep.values())) if a != "baseline"]
    fig, axes = plt.subplots(1, len(SWEEP_KEYS), figsize=(13, 3.8))
    for ax, key in zip(axes, SWEEP_KEYS, strict=True):
        for a in approaches:
            ax.plot([float(q) for q in qs], [sweep[q][a][key] for q in qs], marker="o", label=a)
        ax.set_title(key.replace("_", " "), fontsize=10)
        ax.set_xlabel("risk level Q (quantile planned on)")
        ax.invert_xaxis()
    axes[0].set_ylabel("requests")
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(
        f"Planning against the Q-quantile ({summary['requests']} requests, "
        f"{summary.get('noise', 'gaussian')} prediction noise)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def print_sweep(summary: dict[str, Any]) -> None:
    """The sweep as a table on stdout."""
    print(f"risk sweep ({summary.get('noise', 'gaussian')} noise)")
    print(f"{'Q':>5} {'approach':<11} {'on_time':>8} {'early':>6} {'late':>5} {'failed':>7}")
    for q, block in summary["risk_sweep"].items():
        for a, s in block.items():
            print(
                f"{q:>5} {a:<11} {s['on_time']:>8} {s['early']:>6} {s['late']:>5} {s['failed']:>7}"
            )
