"""``companion``: the per-drone companion computer application.

``companion run --config swarm.toml --drone ID`` runs one drone's companion: it links to the
vehicle, records the flight history, takes part in the federated rounds, follows (or, as the
leader, composes) the delivery plan and flies its vehicle. ``companion check --config FILE``
validates a configuration; ``companion init-config`` writes a commented one to start from. See
``docs/companion.md``.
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
from typing import TYPE_CHECKING

from companion.cli_common import add_common_options, output, setup_logging
from companion.cli_errors import run_reporting_errors

if TYPE_CHECKING:
    from companion.config import SwarmConfig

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
    chk = sub.add_parser("check", help="validate a configuration file")
    chk.add_argument("--config", required=True, type=Path, metavar="FILE.toml")
    ini = sub.add_parser(
        "init-config",
        help="write a commented swarm configuration to start from",
        description="Write a commented swarm configuration (every key, loopback ports, a fresh "
        "random swarm key) that `companion check` accepts.",
    )
    ini.add_argument("--out", type=Path, default=Path("swarm.toml"), metavar="FILE",
                     help="where to write it (swarm.toml); '-' = stdout")  # fmt: skip
    ini.add_argument("--drones", type=int, default=5, metavar="N", help="number of drones (5)")
    ini.add_argument("--scenario", type=Path, metavar="FILE",
                     help="also write a matching sitl-mock scenario here (and use the "
                     "mock-domain predictor)")  # fmt: skip
    ini.add_argument("--force", action="store_true", help="overwrite existing files")
    add_common_options(p)
    return p


class InitConfigError(ValueError):
    """A one-line error of ``companion init-config``."""


def init_config(out: Path, drones: int, force: bool, scenario: Path | None = None) -> int:
    """Write the commented configuration (``companion init-config``); returns the exit code.

    With ``scenario``, also the matching ``sitl-mock`` scenario, and the configuration uses the
    mock-domain predictor (``predictor = "mock"``). Nothing is written if a file
    exists (without ``force``) or the drone count is out of range.
    """
    from companion.config import loads_config
    from companion.config_example import new_key_hex, render_scenario, render_swarm_config

    try:
        text = render_swarm_config(drones, new_key_hex(), "mock" if scenario else "model")
        scenario_text = render_scenario(drones)
    except ValueError as exc:
        raise InitConfigError(str(exc)) from None
    loads_config(text, str(out))  # what we write must be what `check` accepts
    files = [(out, text)] if str(out) != "-" else []
    if scenario is not None:
        files.append((scenario, scenario_text))
    for path, _ in files:
        if path.exists() and not force:
            raise InitConfigError(f"{path} exists (pass --force to overwrite it)")
    if str(out) == "-":
        sys.stdout.write(text)
    log = logging.getLogger("companion")
    for path, body in files:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(body, encoding="utf-8")
        log.info("wrote %s (%d drones)", path, drones)
    if str(out) != "-":
        log.info("check it with: companion check --config %s", out)
    return 0


def _check_predictor(cfg: SwarmConfig, source: Path) -> None:
    """Load a predictor file named by the configuration (``ConfigError`` naming the key)."""
    from companion.config import MOCK_PREDICTOR, ConfigError
    from companion.predict.predictor import Predictor, PredictorError

    if cfg.predictor in ("model", "oracle") or cfg.predictor == str(MOCK_PREDICTOR):
        return
    try:
        Predictor.load(cfg.predictor)
    except PredictorError as exc:
        raise ConfigError(f"{source}: swarm.predictor: {exc}") from None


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
        from companion.mavlink.connection import parse_endpoint

        parse_endpoint(args.vehicle)

    say_log = logging.getLogger(f"companion.d{args.drone}")

    def say(text: str) -> None:
        say_log.info("%s", text)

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
    from companion.mavlink.connection import EndpointError
    from companion.store.state import StateFileError

    setup_logging(args)

    def command() -> int:
        if args.command == "init-config":
            return init_config(args.out, args.drones, args.force, args.scenario)
        if args.command == "check":
            cfg = load_config(args.config)
            _check_predictor(cfg, args.config)
            output(
                f"{args.config}: ok: {len(cfg.drones)} drones, request "
                f"{cfg.request.source_node}->{cfg.request.destination_node}, composer "
                f"{cfg.composer}, predictor {cfg.predictor}"
            )
            return 0
        return asyncio.run(_run(args))

    from companion.store.history import HistoryError

    user_errors = (ConfigError, EndpointError, InitConfigError, HistoryError, StateFileError)
    return run_reporting_errors(PROG, command, user_errors)


if __name__ == "__main__":
    sys.exit(main())
