"""``failsentient``: the project's tools as one installed command.

``failsentient COMMAND ...`` runs ``python -m tools.COMMAND ...`` (same options, same output), so
the tools work from a ``pip install`` as well as from a checkout::

    failsentient experiments composition --requests 200 --out runs/comp
    failsentient skyway build --out net.json
    failsentient demo

``-v``/``-q`` before the command are passed on to it; ``failsentient --version`` and
``failsentient COMMAND --version`` print the package version.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion.cli_common import add_common_options, verbosity

PROG = "failsentient"

COMMANDS: dict[str, tuple[str, str]] = {
    "experiments": ("tools.experiments.__main__", "the paper's composition and prediction "
                    "experiments (composition, prediction)"),
    "skyway": ("tools.skyway", "build, inspect and query skyway networks (build, info, route)"),
    "energy": ("tools.energy", "energy per metre against speed (curve)"),
    "train": ("tools.train", "rebuild the shipped ALFA predictor"),
    "history": ("tools.history", "drones' earlier flights: seed, show, train, wcfl"),
    "demo": ("tools.demo", "the live end-to-end demo (mock swarm, companions, ground monitor)"),
    "swarm-demo": ("tools.swarm_demo", "the demo's delivery in memory (companion cores, mock "
                   "vehicles, a lossy network; no sockets)"),
    "chaos": ("tools.chaos.__main__", "the fault matrix (the demo's delivery under each fault) "
              "and the soak"),
    "bench": ("tools.bench.__main__", "benchmarks that print figures (composer, mock, "
              "companion, replay)"),
}  # fmt: skip
"""Sub-command -> (module with ``main(argv, prog)``, one-line help)."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (the sub-commands parse their own options)."""
    listing = "\n".join(f"  {name:<12} {text}" for name, (_, text) in COMMANDS.items())
    p = argparse.ArgumentParser(
        prog=PROG,
        description=__doc__.split("\n\n")[0].replace("``", ""),
        epilog=f"commands:\n{listing}\n\n`{PROG} COMMAND --help` lists a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("command", choices=list(COMMANDS), metavar="COMMAND", help="see below")
    p.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    add_common_options(p)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``failsentient COMMAND ...``; returns the exit code."""
    args = build_parser().parse_args(argv)
    module = importlib.import_module(COMMANDS[args.command][0])
    v = verbosity(args)
    passed = ["-q"] if v < 0 else ["-v"] * v
    code: int = module.main([*passed, *args.args], prog=f"{PROG} {args.command}")
    return code


if __name__ == "__main__":
    sys.exit(main())
