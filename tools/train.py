"""``python -m tools.train --data DIR --out FILE``: train one plain predictor (MLP or linear).

Trains on every usable flight of an ALFA-processed-style folder (``flights.csv`` + fault
folders) and writes one ``.npz`` (weights, standardiser, target scaling, provenance header).
Deterministic: fixed seed, one torch thread, full-batch training, no data shuffling, so the same
data and options give a byte-identical file.

Since issue 15 the shipped file, ``companion/data/predictor_default.npz``, is the configuration
the nested procedure selects on all flights, rebuilt (with its ``.md``) by::

    python -m tools.experiments prediction --train ../shared/data/alfa/processed \\
        --ship companion/data/predictor_default.npz --out out/nested
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from companion.cli_common import add_common_options, output, setup_logging
from tools._cli import ToolError, run_guarded


def _resolve(data: str | None) -> Path:
    from companion.paths import data_dir

    root = Path(data) if data else data_dir() / "alfa" / "processed"
    if not (root / "flights.csv").is_file() and (root / "alfa/processed/flights.csv").is_file():
        root = root / "alfa" / "processed"
    return root


PROG = "python -m tools.train"
log = logging.getLogger("tools.train")


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    p.add_argument(
        "--data", help="flights folder with flights.csv (default ../shared/data/alfa/processed)"
    )
    p.add_argument("--out", required=True, help="output .npz file")
    p.add_argument("--model", choices=("mlp", "linear"), default="mlp", help="model kind (mlp)")
    p.add_argument("--epochs", type=int, default=3000, help="full-batch epochs (3000)")
    p.add_argument("--seed", type=int, default=0)
    add_common_options(p)
    return p


def train(data: Path, out: Path, kind: str, epochs: int, seed: int) -> str:
    """Train and save; returns a one-line summary."""
    import torch

    from companion.features.alfa import LoadReport, load_processed_folder
    from companion.predict.predictor import History, Predictor, evaluate

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    if epochs < 1:
        raise ToolError("--epochs must be >= 1")
    report = LoadReport()
    flights = load_processed_folder(data, report=report)
    for path, why in report.skipped:
        log.warning("skipped %s: %s", path, why)
    if not flights:
        raise ToolError(f"{data}: no usable flights")
    h = History.from_flights(flights)
    model = Predictor.create(kind, h, seed=seed)
    t0 = time.process_time()
    res = model.train(h, epochs=epochs, record_every=max(1, epochs // 10))
    for epoch, loss in res.curve:
        log.info("epoch %5d  training loss %.4f", epoch, loss)
    fit = evaluate(model, h)
    faults: dict[str, int] = {}
    for f in flights:
        faults[f.fault] = faults.get(f.fault, 0) + 1
    provenance = {
        "data": "ALFA processed flights (Keipour et al., IJRR 2021), see ../shared/data/README.md",
        "flights": len(flights),
        "flights_by_fault": faults,
        "skipped": len(report.skipped),
        "vectors": h.n,
        "epochs": epochs,
        "seed": seed,
        "train_ttf_mae_s": round(fit["ttf_mae_s"], 4),
        "train_uptime_mae_s": round(fit["uptime_mae_s"], 4),
        "command": f"python -m tools.train --data DIR --out FILE --model {kind} "
        f"--epochs {epochs} --seed {seed}",
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out, provenance)
    digest = hashlib.sha256(out.read_bytes()).hexdigest()[:16]
    return (
        f"wrote {out} ({out.stat().st_size} bytes, sha256 {digest}): {kind}, "
        f"{len(flights)} flights, {h.n} vectors, training TTF MAE {fit['ttf_mae_s']:.2f} s, "
        f"uptime MAE {fit['uptime_mae_s']:.2f} s, {time.process_time() - t0:.1f} s CPU"
    )


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)

    def go() -> int:
        output(train(_resolve(args.data), Path(args.out), args.model, args.epochs, args.seed))
        return 0

    return run_guarded(go, prog)


if __name__ == "__main__":
    sys.exit(main())
