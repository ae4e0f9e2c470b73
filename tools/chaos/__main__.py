"""The chaos matrix: the demo's delivery fault-free and under each fault, as a table.

    python -m tools.chaos [--faults a,b,...] [--seed S] [--jobs 2] [--live] [--out DIR]
                          [--json F]
    python -m tools.chaos soak [--runs 20]

In memory (:class:`companion.sim.faults.ChaosSwarm`): deterministic for a seed. ``--live``
adds one live-socket run per fault class (``sitl-mock`` and ``companion run`` processes).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from companion import strict_json
from companion.cli_common import add_common_options, error_line, progress_enabled, setup_logging
from companion.procpool import process_pool
from tools._cli import run_guarded

PROG = "python -m tools.chaos"


def _faults(text: str) -> list[str]:
    from tools.chaos.faults import NAMES

    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown fault {', '.join(bad) or '(none)'}; choose from {','.join(NAMES)}"
        )
    return names


def _matrix(args: argparse.Namespace) -> int:
    from tools.chaos.faults import NAMES
    from tools.chaos.run import Outcome, run_named
    from tools.chaos.table import as_json, markdown, text

    names = args.faults or NAMES
    if "none" not in names:
        names = ["none", *names]
    show = progress_enabled()
    outcomes: list[Outcome] = []
    with process_pool(args.jobs) as pool:
        futs = [pool.submit(run_named, n, args.seed) for n in names]
        for i, f in enumerate(futs):
            o = f.result()
            outcomes.append(o)
            if show:
                print(f"chaos: [{i + 1}/{len(names)}] {o.fault}: {o.delivered}, "
                      f"{'on time' if o.on_time else 'not on time'} ({o.wall_s:.0f} s wall)",
                      file=sys.stderr, flush=True)  # fmt: skip
    if args.live:
        from tools.chaos.live import run_live

        outcomes += run_live(args.live_faults or None, say=_say if show else None)
    print(text(outcomes), end="")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "chaos.md").write_text(markdown(outcomes))
        (args.out / "chaos.json").write_text(
            strict_json.dumps(as_json(outcomes, args.seed), indent=1)
        )
    if args.json is not None:
        args.json.write_text(strict_json.dumps(as_json(outcomes, args.seed), indent=1))
    return 0


def _say(line: str) -> None:
    print(f"chaos: {line}", file=sys.stderr, flush=True)


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The matrix's argument parser (``soak`` has its own: ``PROG soak --help``)."""
    from tools.chaos.faults import NAMES

    p = argparse.ArgumentParser(
        prog=prog, description=__doc__.split("\n\n")[0],
        epilog=f"faults: {', '.join(NAMES)}.  `{prog} soak --help`: the soak.",
    )  # fmt: skip
    p.add_argument("--faults", type=_faults, help="comma-separated faults (default: all)")
    p.add_argument("--seed", type=int, default=0, help="peer-network seed (0)")
    p.add_argument("--jobs", type=int, default=2, help="runs in parallel (2)")
    p.add_argument("--live", action="store_true", help="add the live-socket runs")
    p.add_argument("--live-faults", type=str, default="",
                   help="comma-separated live faults (default: all live ones)")  # fmt: skip
    p.add_argument("--out", type=Path, help="write chaos.md and chaos.json into this folder")
    p.add_argument("--json", type=Path, help="write the table as JSON to this file")
    add_common_options(p)
    return p


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if next((a for a in argv if not a.startswith("-")), None) == "soak":
        from tools.chaos import soak

        argv.remove("soak")
        return soak.main(argv, prog=f"{prog} soak")
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    if args.jobs < 1:
        error_line(prog, "--jobs must be at least 1")
        return 2
    if args.json is not None and not args.json.parent.is_dir():
        error_line(prog, f"--json: no such folder {args.json.parent}")
        return 2
    return run_guarded(lambda: _matrix(args), prog)


if __name__ == "__main__":
    raise SystemExit(main())
