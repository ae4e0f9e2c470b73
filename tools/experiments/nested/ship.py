"""Write the shipped predictor: the configuration the inner CV selects on all training flights,
trained on all of them with seed 0, plus its provenance (``FILE.md`` and the npz header)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from companion.features.vectors import Flight
from companion.predict.predictor import History, Predictor, evaluate
from tools.experiments.nested.candidates import PAPER_LR_EPOCHS, by_name, train_mlp_chunked
from tools.experiments.nested.families import ElapsedPrior
from tools.experiments.nested.run import RunConfig
from tools.experiments.nested.select import Selection

SHIP_SEED = 0


def read_provenance(path: Path) -> dict[str, Any]:
    """The ``provenance`` dict of a predictor ``.npz`` header (``{}`` if it has none)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data["header"].astype(np.uint8)).decode())
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not a predictor file ({exc})") from None
    prov = header.get("provenance", {})
    return prov if isinstance(prov, dict) else {}


def build(name: str, flights: Sequence[Flight], seed: int = SHIP_SEED) -> Predictor:
    """The :class:`Predictor` of candidate ``name`` trained on ``flights`` (deterministic).

    Gated candidates ship their base regressor: the gate is the companion's detector (a
    detection sets time to failure to 0, the detect engineer's wiring)."""
    import torch

    torch.set_num_threads(1)
    c = by_name(name).base
    if c.family == "mlp":
        return train_mlp_chunked(flights, c.hidden, c.epochs, seed)
    if c.family == "paper_lr":
        h = History.from_flights(list(flights))
        torch.manual_seed(seed)
        m = Predictor.create("linear", h, seed=seed)
        m.train(h, epochs=PAPER_LR_EPOCHS, record_every=PAPER_LR_EPOCHS)
        return m
    if c.family == "prior":
        h = History.from_flights(list(flights))
        prior = ElapsedPrior.fit(h.t_s, h.y, h.kind, bin_s=c.bin_s)
        m = Predictor.create("prior", h, hidden=int(prior.table.shape[0]), seed=seed)
        scaled = (prior.table - m.target_mean) / m.target_std
        m.set_weights([scaled, np.array([c.bin_s])])
        return m
    raise ValueError(f"candidate {name!r} ({c.family}) cannot be shipped as a Predictor yet")


def _figures(results: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for scheme, blocks in results.get("nested", {}).get("by_scheme", {}).items():
        entry = {}
        for key in ("better_model", "linear_regression", "mean_baseline"):
            if key in blocks:
                b = blocks[key]
                entry[key] = {
                    k: b[k]
                    for k in ("ttf_mae_s", "ttf_mae_std_s", "ttf_mae_fold_std_s", "uptime_mae_s")
                }
        if "better_model" in blocks:
            entry["selected_counts"] = blocks["better_model"]["selected_counts"]
            entry["ttf_improvement_over_lr_pct"] = blocks["better_model"][
                "ttf_improvement_over_lr_pct"
            ]
        out[scheme] = entry
    return out


def ship(
    path: Path, sel: Selection, flights: Sequence[Flight], results: dict[str, Any], cfg: RunConfig
) -> dict[str, Any]:
    """Train and write ``path`` and ``path.md``; returns the provenance."""
    model = build(sel.winner, flights)
    h = History.from_flights(list(flights))
    fit = evaluate(model, h)
    faults: dict[str, int] = {}
    for f in flights:
        faults[f.fault] = faults.get(f.fault, 0) + 1
    cand = by_name(sel.winner)
    prov: dict[str, Any] = {
        "selected": sel.winner,
        "gated": cand.gated,
        "gate": "time to failure 0 from the online detector's first alarm on (companion.detect)"
        if cand.gated
        else None,
        "selection": "inner CV on all training flights (tools.experiments.nested, "
        f"{cfg.inner_k}-fold by flight, seed {cfg.select_seed})",
        "inner_ttf_mae_s": {k: round(v, 4) for k, v in sel.inner_ttf_mae_s.items()},
        "data": "ALFA processed flights (Keipour et al., IJRR 2021), see ../shared/data/README.md",
        "flights": len(flights),
        "flights_by_fault": faults,
        "vectors": h.n,
        "seed": SHIP_SEED,
        "train_ttf_mae_s": round(fit["ttf_mae_s"], 4),
        "train_uptime_mae_s": round(fit["uptime_mae_s"], 4),
        "nested_figures": _figures(results),
        "command": "python -m tools.experiments prediction --train ../shared/data/alfa/processed "
        "--ship companion/data/predictor_default.npz --out out/nested",
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path, prov)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    prov["sha256_16"] = digest
    path.with_suffix(".md").write_text(provenance_md(path.name, prov), encoding="utf-8")
    return prov


def provenance_md(name: str, prov: dict[str, Any]) -> str:
    """The human-readable provenance next to the shipped file."""
    lines = [
        f"# {name} — the companion's shipped failure predictor",
        "",
        "Written by the nested procedure of issue 15 (one command, deterministic):",
        "",
        f"    {prov['command']}",
        "",
        f"- **Selected configuration**: `{prov['selected']}` — chosen by the inner CV "
        f"({prov['selection']}) among the declared candidates of "
        "`tools/experiments/nested/candidates.py`; trained on all "
        f"{prov['flights']} flights ({prov['vectors']} one-second vectors), seed {prov['seed']}.",
    ]
    if prov["gated"]:
        lines.append(
            "- **Detector-gated**: the file holds the regressor; the live companion's detector "
            "(companion.detect) sets time to failure to 0 from its first alarm on, as in the "
            "nested evaluation."
        )
    lines += [
        f"- **Flights by fault**: {json.dumps(prov['flights_by_fault'])}; no data file is "
        "copied into the repository, only learned weights.",
        f"- **Training fit**: TTF MAE {prov['train_ttf_mae_s']} s, uptime MAE "
        f"{prov['train_uptime_mae_s']} s (training rows; not a held-out figure).",
        "- **Held-out (nested) figures**, TTF MAE mean ± std over seeds (± over outer folds):",
    ]
    for scheme, e in prov["nested_figures"].items():
        if "better_model" not in e:
            continue
        b, lr = e["better_model"], e["linear_regression"]
        lines.append(
            f"  - {scheme}: selected {b['ttf_mae_s']} ± {b['ttf_mae_std_s']} s "
            f"(± {b['ttf_mae_fold_std_s']} over folds) vs paper LR {lr['ttf_mae_s']} s "
            f"({e['ttf_improvement_over_lr_pct']:+} %); selected per fold: "
            f"{json.dumps(e['selected_counts'])}"
        )
    lines += [
        "- **Loaded by**: `companion.predict.predictor.load_default_predictor()`; "
        "`python -m tools.experiments prediction --frozen --test DIR` re-trains exactly this "
        "configuration on `--train` and scores DIR.",
        f"- sha256 (first 16 hex): `{prov['sha256_16']}`.",
        "",
    ]
    return "\n".join(lines)
