"""``sitl-mock``: run a swarm of mock MAVLink vehicles on UDP.

Vehicle i (system id i, component 1) sends to its companion on UDP BASE_PORT+i-1 and to the
ground station, and answers whoever sends it commands on its own socket (ACKs and replies go
to the sender only). The vehicles are as strict as the real autopilot by default: a pre-arm
period after boot (--prearm-s), GUIDED-only takeoff on ArduPilot, and so on (--lenient: off).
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

from companion.cli_common import add_common_options, setup_logging
from companion.cli_errors import bind_problem, dir_problem, run_reporting_errors
from companion.core.skyway import SkywayError, network_or_default
from companion.mavlink.connection import EndpointError, parse_endpoint
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import Scenario, ScenarioError, load_scenario
from sitl_mock.serial_edge import (
    SerialSpec,
    SerialSpecError,
    VehicleSerialLink,
    attach_serial,
    parse_serial_spec,
)
from sitl_mock.server import Swarm, SwarmConfig

PROG = "sitl-mock"
log = logging.getLogger("sitl_mock")


class CliError(Exception):
    """A one-line user error."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=PROG, description=__doc__)
    p.add_argument("--swarm", type=int, default=1, metavar="N", help="number of vehicles (1)")
    p.add_argument("--network", type=Path, metavar="FILE", help="skyway network JSON (default: "
                   "the committed 208-node Manhattan network)")  # fmt: skip
    p.add_argument("--scenario", type=Path, metavar="FILE.toml",
                   help="payloads, start nodes, failures, link loss (docs/sitl_mock.md), or a "
                   "built-in name: 'demo' (exactly what make demo flies), 'showcase'")  # fmt: skip
    p.add_argument("--speedup", type=float, default=1.0, metavar="X",
                   help="simulated seconds per wall second (1)")  # fmt: skip
    p.add_argument("--base-port", type=int, default=14540, metavar="PORT",
                   help="companion port of vehicle 1; vehicle i uses PORT+i-1 (14540)")  # fmt: skip
    p.add_argument("--companion-host", default="127.0.0.1", metavar="HOST",
                   help="where the companions listen (127.0.0.1)")  # fmt: skip
    p.add_argument("--bind", default="127.0.0.1", metavar="HOST",
                   help="address the vehicles' sockets bind to (127.0.0.1)")  # fmt: skip
    p.add_argument(
        "--gcs",
        default="udpout:127.0.0.1:14550",
        metavar="udpout:H:P",
        help="ground station to send to, or 'none' (udpout:127.0.0.1:14550)",
    )
    p.add_argument("--sign-key", metavar="HEX", help="MAVLink 2 signing key, 64 hex digits")
    p.add_argument("--record", type=Path, metavar="DIR", help="write one tlog per vehicle here")
    p.add_argument("--truth", type=Path, metavar="FILE", help="ground truth JSON (default: "
                   "DIR/ground_truth.json with --record)")  # fmt: skip
    p.add_argument("--autopilot", choices=[a.value for a in Autopilot], default="ardupilot",
                   help="which autopilot to imitate, as strictly as the real one (ardupilot): "
                   "ArduCopter takes off in GUIDED only, refuses NaN in COMMAND_LONG params, "
                   "uses mission item 0 as home, refuses AUTO without a takeoff item; PX4 "
                   "flies its Takeoff/Hold/Land modes (docs/sitl_mock.md)")  # fmt: skip
    p.add_argument("--prearm-s", type=float, default=10.0, metavar="S",
                   help="simulated seconds after boot without GPS fix / EKF, arming refused "
                   "('PreArm: Need 3D Fix'); 0 = ready at once (10)")  # fmt: skip
    p.add_argument("--no-reposition", action="store_true",
                   help="answer DO_REPOSITION with UNSUPPORTED, as ArduCopter 4.0 and older "
                   "(then SET_POSITION_TARGET_GLOBAL_INT in GUIDED is the way)")  # fmt: skip
    p.add_argument("--lenient", action="store_true",
                   help="the old forgiving mock: no pre-arm period, takeoff in any mode, NaN "
                   "accepted, mission item 0 flown")  # fmt: skip
    p.add_argument("--serial", action="append", default=[], metavar="N=pty[:LINK]|N=DEV,BAUD",
                   help="vehicle N's companion link on a new pseudo-terminal (its path is "
                   "printed; :LINK adds a symlink) or a serial device, instead of UDP; "
                   "repeatable (docs/connecting.md)")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--status-every", type=float, default=5.0, metavar="S",
                   help="log a status line every S wall seconds (5; 0 = never)")  # fmt: skip
    add_common_options(p)  # -v also logs dropped datagrams and each vehicle's socket
    return p


def parse_gcs(text: str) -> tuple[str, int] | None:
    """``udpout:HOST:PORT`` (any udpout form of :mod:`companion.mavlink.connection`) -> (host,
    port); ``none`` -> None."""
    if text.strip().lower() == "none":
        return None
    try:
        ep = parse_endpoint(text)
    except EndpointError as exc:
        raise CliError(f"--gcs must look like udpout:HOST:PORT or be 'none' ({exc})") from None
    if ep.scheme != "udpout":
        raise CliError(f"--gcs must look like udpout:HOST:PORT or be 'none', got {text!r}")
    return ep.host, ep.port


def parse_key(text: str | None) -> bytes | None:
    """64 hex digits -> 32-byte key."""
    if text is None:
        return None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise CliError("--sign-key must be hexadecimal") from None
    if len(key) != 32:
        raise CliError(f"--sign-key must be 64 hex digits (32 bytes), got {len(text)} digits")
    return key


def make_config(args: argparse.Namespace) -> SwarmConfig:
    """Validate arguments into a :class:`SwarmConfig`."""
    if not 1 <= args.swarm <= 255:
        raise CliError(f"--swarm must be 1..255, got {args.swarm}")
    if not 0.0 < args.speedup <= 1000.0:
        raise CliError(f"--speedup must be in (0, 1000], got {args.speedup:g}")
    if not 1 <= args.base_port <= 65535 - args.swarm + 1:
        raise CliError(f"--base-port {args.base_port} leaves no room for {args.swarm} vehicles")
    if not 0.0 <= args.prearm_s <= 3600.0:
        raise CliError(f"--prearm-s must be 0..3600 simulated seconds, got {args.prearm_s:g}")
    if args.duration is not None and not args.duration > 0.0:
        raise CliError(f"--duration must be positive, got {args.duration:g}")
    try:
        network = network_or_default(args.network)
    except SkywayError as exc:
        raise CliError(str(exc)) from None
    scenario = load_scenario(args.scenario) if args.scenario is not None else Scenario()
    truth = args.truth
    if truth is None and args.record is not None:
        truth = args.record / "ground_truth.json"
    for flag, path in (
        ("--record", args.record),
        ("--truth", None if truth is None else truth.parent),
    ):
        problem = None if path is None else dir_problem(flag, path)
        if problem is not None:
            raise CliError(problem)
    return SwarmConfig(
        count=args.swarm,
        network=network,
        scenario=scenario,
        autopilot=Autopilot(args.autopilot),
        speedup=args.speedup,
        base_port=args.base_port,
        companion_host=args.companion_host,
        bind_host=args.bind,
        gcs=parse_gcs(args.gcs),
        sign_key=parse_key(args.sign_key),
        record_dir=args.record,
        truth_path=truth,
        strict=not args.lenient,
        prearm_s=args.prearm_s,
        reposition_supported=not args.no_reposition,
    )


async def _open_serial(swarm: Swarm, serial: Sequence[SerialSpec]) -> list[VehicleSerialLink]:
    """Attach the ``--serial`` links (closing the swarm if one fails); print each path."""
    try:
        links = await attach_serial(swarm, serial)
    except BaseException:
        swarm.close()
        raise
    for link in links:
        log.info("%s", link.describe())
        print(f"serial: vehicle {link.spec.sysid} {link.path}", flush=True)
    return links


async def _run(
    config: SwarmConfig,
    duration: float | None,
    status_every: float,
    serial: Sequence[SerialSpec] = (),
) -> int:
    swarm = Swarm(config)
    try:
        await swarm.start()
    except OSError as exc:
        problem = bind_problem(exc)
        if problem is None:
            raise
        raise CliError(f"--bind {config.bind_host} {problem}") from None
    links = await _open_serial(swarm, serial)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, swarm.stop)
    ports = ", ".join(f"#{ep.vehicle.sysid}:{ep.local_port}" for ep in swarm.endpoints)
    log.info(
        "%d vehicle(s) (%s) at x%g; sockets %s; companions on %s:%d+",
        len(swarm.vehicles), config.autopilot.value, config.speedup, ports,
        config.companion_host, config.base_port,
    )  # fmt: skip

    def status(s: Swarm) -> None:
        log.info("%s", s.status_line())

    try:
        await swarm.run(duration, status if status_every > 0 else None, status_every or 5.0)
    finally:
        for link in links:
            link.close()
    dropped = {
        k: sum(v.stats.as_dict()[k] for v in swarm.vehicles)
        for k in ("bad_frames", "truncated", "bad_signature", "other_target", "unknown_msgid",
                  "malformed", "unsupported_command", "handler_errors")
    }  # fmt: skip
    sent = sum(v.stats.messages_out for v in swarm.vehicles)
    bad = ", ".join(f"{k} {n}" for k, n in dropped.items() if n) or "none"
    log.info(
        "stopped at t=%.1fs; %d messages sent; dropped input: %s",
        max(v.now_s for v in swarm.vehicles), sent, bad,
    )  # fmt: skip
    if config.truth_path is not None:
        log.info("ground truth in %s", config.truth_path)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    setup_logging(args)

    def command() -> int:
        config = make_config(args)
        serial = [parse_serial_spec(x) for x in args.serial]
        return asyncio.run(_run(config, args.duration, args.status_every, serial))

    return run_reporting_errors(PROG, command, (CliError, ScenarioError, SerialSpecError))


if __name__ == "__main__":
    sys.exit(main())
