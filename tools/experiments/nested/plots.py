"""Figures of a nested run: held-out TTF MAE with spreads, per scheme; WCFL variants."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def plots(out: Path, results: dict[str, Any]) -> None:
    """``OUT/nested.png`` (models per outer scheme, error bars = std over outer folds) and
    ``OUT/wcfl_variants.png`` (NCFL / WCFL variants, error bars = std over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    schemes = results["nested"]["by_scheme"]
    keys = (
        ("mean_baseline", "mean"),
        ("linear_regression", "paper LR"),
        ("better_model", "selected"),
    )
    fig, ax = plt.subplots(figsize=(6, 4))
    width = 0.8 / max(len(schemes), 1)
    for i, (scheme, blocks) in enumerate(schemes.items()):
        xs = [j + i * width for j in range(len(keys))]
        ys = [blocks[k]["ttf_mae_s"] for k, _ in keys]
        es = [blocks[k]["ttf_mae_fold_std_s"] for k, _ in keys]
        ax.bar(xs, ys, width, yerr=es, capsize=3, label=scheme)
    ax.set_xticks([j + 0.4 - width / 2 for j in range(len(keys))], [n for _, n in keys])
    ax.set_ylabel("held-out time-to-failure MAE (s)")
    ax.set_title("Nested evaluation on ALFA (error bars: std over outer folds)")
    ax.legend(title="outer folds")
    fig.tight_layout()
    fig.savefig(out / "nested.png", dpi=120)
    plt.close(fig)
    variants = results.get("wcfl_variants")
    if not variants:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    names = list(variants)
    ax.bar(
        names,
        [variants[n]["ttf_mae_s"] for n in names],
        yerr=[variants[n]["ttf_mae_std_s"] for n in names],
        capsize=3,
    )
    ax.set_ylabel("TTF MAE on the legs after the first (s)")
    ax.set_title(f"NCFL / WCFL variants ({results['headline_scheme']}; error bars: std over seeds)")
    ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    fig.savefig(out / "wcfl_variants.png", dpi=120)
    plt.close(fig)
