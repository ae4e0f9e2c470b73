"""``python -m tools.history``: a drone's earlier flights as *old history*, flown offline.

Argument parsing and printing only: the flying is :mod:`sitl_mock.offline` (the companion's
own pilot, endpoint and vehicle view against the sans-IO mock vehicle, in vehicle time), the
seeding :mod:`sitl_mock.seed` (SQLite writing: :mod:`companion.store.earlier`), the training and
WCFL fleets :mod:`sitl_mock.mock_fleet`.

``seed``
    Flies each drone's earlier flights offline (:func:`sitl_mock.offline.fly`: take-off, a
    cruise of a few kilometres with turns at a random speed, with per-drone seeded random soft
    failures whose wear precursor grows before the onset) and writes the 1-s vectors, energy
    samples and the failure label to each drone's
    :class:`~companion.store.history.FlightHistory` SQLite file (``DIR/drone<ID>.sqlite``, the
    file the live companion opens) as flights ``earlier-01``, ``earlier-02``, ... A flight already
    in the file is skipped (idempotent: the rows have natural keys, so nothing is duplicated).
``train``
    Trains the mock-domain initial model (the shipped ``companion/data/predictor_mock.npz``) on the
    seeded flights of a *separate* fleet (``--seed``), so the demo drones' own old history is never
    in it. Deterministic (one torch thread, fixed seed, full batch): byte-identical output.
``show``
    Counts per drone of a seeded folder.
``wcfl``
    WCFL against NCFL in the mock domain (where a failure has a precursor): ``--drones`` drones,
    each with its own seeded non-IID failure parameters
    (:func:`sitl_mock.offline.plan_flights`), fly ``--flights`` earlier flights (old history)
    and ``--current`` later ones (the held-out current flights) offline; then
    :mod:`companion.predict.wcfl`'s protocol (NCFL one shot on the old history; WCFL reveals
    each current flight node by node and every scored row is predicted before it is revealed)
    for ``w = 0`` (control) and each ``--weights``, one fleet and model seed per ``--seeds``;
    writes ``OUT/results.json`` (TTF/uptime MAE, mean +- std over seeds).

Examples::

    python -m tools.history seed --config companion/configs/demo_swarm.toml --flights 4 --out DIR
    python -m tools.history train --config companion/configs/demo_swarm.toml \\
        --out companion/data/predictor_mock.npz
    python -m tools.history show --out DIR
    python -m tools.history wcfl --drones 5 --flights 6 --current 2 --out out/wcfl_mock
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from companion import strict_json
from companion.cli_common import add_common_options, output, setup_logging
from sitl_mock.mock_fleet import fmt_w, train_model, wcfl_mock
from sitl_mock.offline import DEFAULT_FLIGHT_S, DEFAULT_SEED
from sitl_mock.seed import seed_folder
from tools._cli import ToolError, run_guarded

PROG = "python -m tools.history"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("seed", help="fly each drone's earlier flights into its history store")
    s.add_argument("--config", type=Path, required=True, help="swarm configuration (TOML)")
    s.add_argument("--out", type=Path, required=True, help="history folder (drone<ID>.sqlite)")
    s.add_argument("--flights", type=int, default=4, help="earlier flights per drone (4)")
    s.add_argument("--duration", type=float, default=DEFAULT_FLIGHT_S, help="flight time s (240)")
    s.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"fleet seed ({DEFAULT_SEED})")
    s.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    t = sub.add_parser("train", help="train the shipped mock-domain initial model")
    t.add_argument("--config", type=Path, required=True, help="swarm configuration (TOML)")
    t.add_argument("--out", type=Path, required=True, help="output .npz")
    t.add_argument("--work", type=Path, help="folder for the training fleet's histories")
    t.add_argument("--flights", type=int, default=8, help="flights per drone (8)")
    t.add_argument("--epochs", type=int, default=2000, help="full-batch epochs (2000)")
    w = sub.add_parser("show", help="what a seeded folder holds")
    w.add_argument("--out", type=Path, required=True, help="history folder")
    c = sub.add_parser("wcfl", help="WCFL vs NCFL on mock fleets (failures with a precursor)")
    c.add_argument("--drones", type=int, default=5, help="drones K (5)")
    c.add_argument("--flights", type=int, default=6, help="old-history flights per drone (6)")
    c.add_argument("--current", type=int, default=2, help="current flights per drone (2)")
    c.add_argument("--duration", type=float, default=DEFAULT_FLIGHT_S, help="flight time s (240)")
    c.add_argument("--weights", default="1,2,3,5", help="WCFL weights besides w=0 (1,2,3,5)")
    c.add_argument("--seeds", default="0,1,2", help="fleet + model seeds (0,1,2)")
    c.add_argument("--nodes", type=int, default=3, help="legs of a current mission (3)")
    c.add_argument(
        "--protocol",
        choices=("within", "legs"),
        default="within",
        help="'within' = each current flight cut at the node times (default); 'legs' = each "
        "drone's current flights flown as the legs of one delivery, NODES at a time",
    )
    c.add_argument(
        "--model", choices=("linear", "mlp"), default="linear", help="NCFL/WCFL model (linear)"
    )
    c.add_argument("--pretrain-rounds", type=int, default=60, help="NCFL FedAvg rounds (60)")
    c.add_argument("--node-rounds", type=int, default=5, help="WCFL rounds at every node (5)")
    c.add_argument("--local-epochs", type=int, default=50, help="epochs per round (50)")
    c.add_argument(
        "--new-history",
        choices=("all", "exact"),
        default="all",
        help="WCFL new history: every revealed row (default) or only exact-label rows",
    )
    c.add_argument("--jobs", type=int, default=2, help="worker processes for flying (2)")
    c.add_argument("--out", type=Path, required=True, help="output folder (results.json)")
    add_common_options(p)
    return p


def _run(args: argparse.Namespace) -> int:
    log = logging.getLogger("tools.history")

    def say(text: str) -> None:
        log.info("%s", text)

    if args.cmd == "seed":
        if not args.config.is_file():
            raise ToolError(f"--config: no such file {args.config}")
        t0 = time.monotonic()
        res = seed_folder(
            args.config, args.out, flights=args.flights, seed=args.seed,
            duration_s=args.duration, jobs=args.jobs, say=say,
        )  # fmt: skip
        flown = sum(r.flown for r in res)
        output(
            f"seeded {args.out}: {flown} flights flown, "
            f"{sum(r.skipped for r in res)} already there, "
            f"{sum(r.cpu_s for r in res):.1f} s CPU, {time.monotonic() - t0:.1f} s wall"
        )
        return 0
    if args.cmd == "train":
        if not args.config.is_file():
            raise ToolError(f"--config: no such file {args.config}")
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            work = args.work or Path(tmp)
            output(
                train_model(args.config, args.out, work, flights=args.flights, epochs=args.epochs)
            )
        return 0
    if args.cmd == "wcfl":
        return _run_wcfl(args, say)
    from companion.store.history import FlightHistory

    files = sorted(args.out.glob("drone*.sqlite"))
    if not files:
        raise ToolError(f"--out: no drone<ID>.sqlite in {args.out}")
    for fp in files:
        did = int(fp.stem.removeprefix("drone"))
        with FlightHistory.open(fp, did) as store:
            fl = store.flights()
            fails = len(store.labels("all", kind="soft_failure"))
            output(f"drone {did}: {len(fl)} flights, {fails} soft failures, {store.counts()}")
    return 0


def _run_wcfl(args: argparse.Namespace, say: Callable[[str], None]) -> int:
    import torch

    try:
        weights = [float(w) for w in args.weights.split(",") if w.strip()]
        seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
    except ValueError:
        raise ToolError("--weights / --seeds: comma-separated numbers") from None
    if not weights or any(not 0 < w < 1e6 for w in weights):
        raise ToolError("--weights: need one or more weights > 0")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ToolError("--seeds: need one or more distinct integers")
    for name in ("drones", "flights", "current", "pretrain_rounds", "node_rounds", "local_epochs"):
        if getattr(args, name) < 1:
            raise ToolError(f"--{name.replace('_', '-')} must be >= 1")
    if args.nodes < 2:
        raise ToolError("--nodes must be >= 2")
    if args.protocol == "legs" and not 2 <= args.current <= args.nodes:
        raise ToolError(
            "--protocol legs flies each drone's current flights as one delivery: needs "
            "2 <= --current <= --nodes (the first leg is never scored)"
        )
    if not 60.0 <= args.duration <= 3600.0:
        raise ToolError("--duration must be within 60..3600 s")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    t0 = time.monotonic()
    res = wcfl_mock(
        drones=args.drones, flights=args.flights, current=args.current, weights=weights,
        seeds=seeds, duration_s=args.duration, nodes=args.nodes,
        pretrain_rounds=args.pretrain_rounds, node_rounds=args.node_rounds,
        local_epochs=args.local_epochs, new_history=args.new_history, protocol=args.protocol,
        model=args.model, jobs=args.jobs, say=say,
    )  # fmt: skip
    res["wall_s"] = round(time.monotonic() - t0, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(
        strict_json.dumps(res, indent=2) + "\n", encoding="utf-8"
    )
    for key in ["mean_baseline", "ncfl", "w0", *(f"w{fmt_w(w)}" for w in weights)]:
        b = res[key]
        gain = (
            f", vs NCFL {b['ttf_gain_over_ncfl_pct']:+.2f} "
            f"+- {b['ttf_gain_over_ncfl_pct_std']:.2f} %"
            if "ttf_gain_over_ncfl_pct" in b
            else ""
        )
        output(
            f"{key:>13}: TTF MAE {b['ttf_mae_s']:.2f} +- {b['ttf_mae_std_s']:.2f} s, "
            f"uptime MAE {b['uptime_mae_s']:.2f} +- {b['uptime_mae_std_s']:.2f} s{gain}"
        )
    logging.getLogger("tools.history").info(
        "wrote %s (%s s wall)", args.out / "results.json", res["wall_s"]
    )
    return 0


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    sys.exit(main())
