"""``companion``: the per-drone companion computer application.

``companion run --config swarm.toml --drone ID`` runs one drone's companion: it links to the
vehicle, records the flight history, takes part in the federated rounds, follows (or, as the
leader, composes) the delivery plan and flies its vehicle. ``companion check --config FILE``
validates a configuration. See ``docs/companion.md``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from companion.cli_errors import run_reporting_errors

PROG = "companion"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    run = sub.add_parser("run", help="run one drone's companion", description="Run one drone's "
                         "companion until the delivery is done (or --timeout).")  # fmt: skip
    run.add_argument("--config", required=True, type=Path, metavar="FILE.toml",
                     help="swarm configuration (see docs/companion.md)")  # fmt: skip
    run.add_argument("--drone", required=True, type=int, metavar="ID", help="this drone's id")
    run.add_argument("--composer", metavar="NAME", help="override the composer (baseline, greedy,"
                     " heuristic, lookaheadK, exhaustive, optimal)")  # fmt: skip
    run.add_argument("--vehicle", metavar="CONN", help="override this drone's vehicle connection"
                     " string (udpin:H:P, udpout:H:P, tcp:H:P)")  # fmt: skip
    run.add_argument("--sign-key", metavar="HEX", help="MAVLink 2 signing key of the vehicle "
                     "link, 64 hex digits (overrides swarm.sign_key)")  # fmt: skip
    run.add_argument("--run-dir", type=Path, metavar="DIR",
                     help="write companion<ID>.json (this companion's report) here")  # fmt: skip
    run.add_argument("--timeout", type=float, metavar="S", help="give up after S wall seconds")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    run.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    chk = sub.add_parser("check", help="validate a configuration file")
    chk.add_argument("--config", required=True, type=Path, metavar="FILE.toml")
    return p


async def _run(args: argparse.Namespace) -> int:
    from companion.app.runtime import Companion
    from companion.config import load_config

    cfg = load_config(args.config)
    if args.sign_key is not None:
        import dataclasses

        from companion.config import ConfigError
        from companion.link.codec import SigningError, parse_sign_key

        try:
            parse_sign_key(args.sign_key)
        except SigningError as exc:
            raise ConfigError(f"--sign-key: {exc}") from None
        cfg = dataclasses.replace(cfg, sign_key_hex=args.sign_key)
    if args.composer is not None:
        from companion.config import ConfigError, check_composer

        check_composer(args.composer, lambda m: ConfigError(f"--composer: {m}"))
    if args.vehicle is not None:
        from companion.link.endpoints import parse_endpoint

        parse_endpoint(args.vehicle)

    def say(text: str) -> None:
        if not args.quiet:
            print(f"{PROG}: {text}", file=sys.stderr, flush=True)

    app = Companion(
        cfg,
        args.drone,
        composer=args.composer,
        run_dir=args.run_dir,
        say=say,
        vehicle_override=args.vehicle,
    )
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, app.stop)
    return await app.run(args.timeout)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    from companion.config import ConfigError, load_config
    from companion.link.endpoints import EndpointError

    logging.basicConfig(
        level=logging.DEBUG if getattr(args, "verbose", False) else logging.WARNING,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )

    def command() -> int:
        if args.command == "check":
            cfg = load_config(args.config)
            print(
                f"{args.config}: ok: {len(cfg.drones)} drones, request "
                f"{cfg.request.source_node}->{cfg.request.destination_node}, composer "
                f"{cfg.composer}, predictor {cfg.predictor}"
            )
            return 0
        return asyncio.run(_run(args))

    return run_reporting_errors(PROG, command, (ConfigError, EndpointError))


if __name__ == "__main__":
    sys.exit(main())
