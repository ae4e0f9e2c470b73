"""``python -m tools.sitl_test``: fly companions against real ArduCopter SITL instances.

For each ``--drones N`` (repeatable; ``make sitl-test`` runs 1 and 3) the harness starts N
``arducopter`` instances (``-I0..N-1``, each in its own directory under the run folder, homes at
the source node's pad a few metres apart, ``--speedup 5``), writes the swarm configuration for N
companions (``tcp:127.0.0.1:5760+10i``, a one-leg request, peers on free loopback ports, the
history inside the run folder), runs ``companion run`` for every drone and an independent
watcher on every SITL's SERIAL1 (``5762+10i``) that records what the vehicle really did. It
prints progress lines, then a table (power-up to departure, leg time planned vs flown, landing
error from the destination pad) and writes ``summary.json`` in the run folder. ``--flights K``
flies each run K times in a row (``nN/flight<k>/``) with one companion history (``nN/history``),
each flight a new request id, so the later flights plan with what the earlier ones learned (the
power curve, docs/real_sitl.md). Exit 0 only when
every drone of every run landed within 5 m of the pad; 1 when one did not; 2 on a usage error.

Every process it starts is stopped on exit, on ``--timeout`` and on Ctrl-C (its own process
group, by its pid). Without ``--arducopter`` (or ``ARDUCOPTER`` in the environment) it prints
one "skipped" line and exits 0. What the real SITL does is in ``docs/real_sitl.md``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from companion import strict_json
from companion.cli_common import add_common_options, error_line, setup_logging
from companion.core.skyway import default_network
from companion.mavlink.modes import COPTER_MODES
from companion.paths import runs_dir
from tools._cli import ToolError, run_guarded
from tools.sitl.envelope_figures import EnvelopeFigures, envelope_figures, format_envelope_table
from tools.sitl.layout import (
    Home,
    Instance,
    arducopter_argv,
    instance_defaults,
    plan_instances,
)
from tools.sitl.procs import Child, free_udp_ports, relay, tcp_free, watch
from tools.sitl.summary import DroneResult, distance_m, drone_result, format_table, summary_dict
from tools.sitl.summary import verdict as all_landed
from tools.sitl.swarm_config import DEMO_SWARM, LegRequest, swarm_config_toml
from tools.sitl.tap import CommandTap
from tools.sitl.watch import Truth, TruthWatcher

PROG = "python -m tools.sitl_test"
SKIP_LINE = (
    "sitl-test: skipped: set ARDUCOPTER=/path/to/arducopter (and SITL_DEFAULTS=/path/copter.parm)"
)
GROUND_AMSL_M = 10.0
"""Pad altitude above mean sea level given to ``--home`` (the mock's ``GROUND_AMSL_M``)."""
READY_LINE = "Waiting for connection"
"""What SITL prints once SERIAL0 listens (it does not simulate until a client connects)."""
log = logging.getLogger("tools.sitl_test")


def companion_argv(config: Path, drone: int, run_dir: Path, timeout_s: float) -> list[str]:
    """``companion run`` for one drone (its own ``--timeout`` ends it before the harness's)."""
    return [sys.executable, "-m", "companion.cli", "run", "--config", str(config),
            "--drone", str(drone), "--run-dir", str(run_dir),
            "--timeout", f"{timeout_s:g}"]  # fmt: skip


def drone_state(t: Truth, pad: tuple[float, float]) -> str:
    """A short progress word for one drone."""
    if not t.heartbeats:
        return "no link yet"
    mode = COPTER_MODES.get(t.mode or 0, str(t.mode))
    where = ""
    if t.lat_deg is not None and t.lon_deg is not None:
        where = f", {distance_m(t.lat_deg, t.lon_deg, *pad):.0f} m to pad"
    flight = t.last_flight
    if flight is not None and flight.landed_boot_s is not None:
        return f"landed{where}"
    alt = f" {t.rel_alt_m:.1f} m up" if t.rel_alt_m is not None else ""
    boot = f"boot {t.last_boot_s:.0f} s " if t.last_boot_s is not None else ""
    return f"{boot}{mode} {'armed' if t.armed else 'disarmed'}{alt}{where}"


async def fly(
    args: argparse.Namespace,
    n: int,
    run_dir: Path,
    say: Any,
    flight: int = 1,
    history_dir: Path | None = None,
) -> list[DroneResult]:
    """One run with ``n`` drones (request id ``flight``; the companions' history in
    ``history_dir``, default ``run_dir/history``); returns their results (processes stopped on
    any exit)."""
    net = default_network()
    src, dst = net.node(args.source), net.node(args.destination)
    pad = (dst.lat_deg, dst.lon_deg)
    home = Home(src.lat_deg, src.lon_deg, GROUND_AMSL_M)
    instances = plan_instances(n, home, run_dir, first=args.first_instance)
    for inst in instances:
        for port in (inst.tcp_port, inst.watch_port):
            if not tcp_free(port):
                raise ToolError(f"TCP port {port} is in use (another SITL?): stop it first")
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg_path = run_dir / "swarm.toml"
    request = LegRequest(args.source, args.destination, 0.0, args.window_end_s, flight)
    taps = [CommandTap() for _ in instances] if args.tap else []
    relays = [await relay(inst.tcp_port, tap) for inst, tap in zip(instances, taps, strict=False)]
    vehicles = [f"tcp:127.0.0.1:{r.sockets[0].getsockname()[1]}" for r in relays] or None
    cfg_path.write_text(
        swarm_config_toml(DEMO_SWARM.read_text(), instances, free_udp_ports(n),
                          history_dir or run_dir / "history", request, vehicles)
    )  # fmt: skip
    sitls: list[Child] = []
    comps: list[Child] = []
    watchers = [TruthWatcher(inst.sysid) for inst in instances]
    stop = asyncio.Event()
    tasks: list[asyncio.Task[None]] = []
    t0 = time.monotonic()
    try:
        base = None if args.defaults is None else args.defaults.read_text()
        for inst in instances:
            inst.workdir.mkdir(parents=True, exist_ok=True)
            defaults = inst.workdir / "defaults.parm"
            defaults.write_text(instance_defaults(base, inst.sysid))
            argv = arducopter_argv(args.arducopter, inst, defaults, args.speedup)
            sitls.append(Child(f"sitl{inst.index}", argv, inst.workdir, inst.workdir / "sitl.log"))
        await _wait_listening(sitls, instances, t0 + 20.0)
        say(f"n={n}: {n} SITL instance(s) listening on {[i.tcp_port for i in instances]}")
        for i, inst in enumerate(instances):
            drone = inst.drone
            argv = companion_argv(cfg_path, drone, run_dir, max(10.0, args.timeout - 10.0))
            comps.append(
                Child(f"companion{drone}", argv, run_dir, run_dir / f"companion{drone}.log")
            )
            tasks.append(asyncio.create_task(watch(inst.watch_port, watchers[i], stop)))
        await _until_done(args, comps, sitls, watchers, pad, t0, say)
    finally:
        stop.set()
        for c in comps:
            c.stop(signal.SIGINT)
        for task in tasks:
            task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await asyncio.gather(*tasks, return_exceptions=True)
        for s in sitls:
            s.stop(signal.SIGTERM, 2.0)
        for r in relays:
            r.close()
    return _results(args, instances, watchers, comps, sitls, pad, run_dir, taps)


async def _wait_listening(sitls: list[Child], instances: Sequence[Instance], until: float) -> None:
    while time.monotonic() < until:
        for s in sitls:
            lines = s.lines()
            if any("bind failed" in ln for ln in lines) or not s.alive():
                raise ToolError(f"{s.name} did not start: {(lines or ['no output'])[-1]}")
        if all(any(READY_LINE in ln for ln in s.lines()) for s in sitls):
            return
        await asyncio.sleep(0.2)
    raise ToolError(f"SITL did not listen on {[i.tcp_port for i in instances]} within 20 s")


async def _until_done(
    args: argparse.Namespace,
    comps: list[Child],
    sitls: list[Child],
    watchers: list[TruthWatcher],
    pad: tuple[float, float],
    t0: float,
    say: Any,
) -> None:
    next_say = t0 + args.progress_s
    landed_since: dict[int, float] = {}
    dead_since: dict[int, float] = {}
    while (now := time.monotonic()) < t0 + args.timeout:
        truths = [w.truth() for w in watchers]
        for i, t in enumerate(truths):
            f = t.last_flight
            if f is not None and f.landed_boot_s is not None:
                landed_since.setdefault(i, now)
            else:
                landed_since.pop(i, None)
        for i, s in enumerate(sitls):
            if not s.alive():
                dead_since.setdefault(i, now)  # give its companion time to log what failed
        finished = [
            (i in landed_since and now - landed_since[i] > args.settle_s)
            or (i in dead_since and now - dead_since[i] > args.settle_s)
            or not comps[i].alive()
            for i in range(len(comps))
        ]
        if all(finished):
            say(f"t+{now - t0:.0f} s: every drone finished")
            return
        if now >= next_say:
            next_say = now + args.progress_s
            states = "; ".join(f"d{i + 1} {drone_state(t, pad)}" for i, t in enumerate(truths))
            say(f"t+{now - t0:.0f} s: {states}")
        await asyncio.sleep(0.5)
    say(f"t+{args.timeout:.0f} s: --timeout reached, stopping")


def _results(
    args: argparse.Namespace,
    instances: Sequence[Instance],
    watchers: list[TruthWatcher],
    comps: list[Child],
    sitls: list[Child],
    pad: tuple[float, float],
    run_dir: Path,
    taps: Sequence[CommandTap] = (),
) -> list[DroneResult]:
    out = []
    for i, (inst, w, c, s) in enumerate(zip(instances, watchers, comps, sitls, strict=False)):
        tapped = taps[i].findings() if taps else []
        if taps:
            cmds = taps[i].commands()
            t_first = cmds[0].wall_s if cmds else 0.0
            lines_out = [f"+{x.wall_s - t_first:.2f} s {x.via} {x.name} {x.params} mode={x.mode} "
                         f"result={x.result}" for x in cmds]  # fmt: skip
            (run_dir / f"tap{inst.drone}.log").write_text("\n".join(lines_out) + "\n")
        drone = inst.drone
        report_path = run_dir / f"companion{drone}.json"
        report = None
        with contextlib.suppress(OSError, ValueError):
            report = json.loads(report_path.read_text())
        lines = c.lines()
        notes = []
        if not any("vehicle link up" in ln for ln in lines):
            notes.append("the companion never logged 'vehicle link up'")
        if c.p.returncode not in (None, 0, -signal.SIGINT, 130):
            tail = next((ln for ln in reversed(lines) if "error" in ln.lower()), "")
            notes.append(f"companion exited {c.p.returncode}{': ' + tail if tail else ''}")
        notes += [f"sent {f}" for f in tapped]
        out.append(
            drone_result(drone, inst.index, w.truth(), report, pad, f"node {args.destination}",
                         args.speedup, lines, s.lines(), notes=notes)
        )  # fmt: skip
    # when fewer companions started than instances (a start-up error), judge the rest too
    for inst, w in list(zip(instances, watchers, strict=True))[len(comps) :]:
        out.append(
            drone_result(inst.drone, inst.index, w.truth(), None, pad,
                         f"node {args.destination}", args.speedup, notes=["never started"])
        )  # fmt: skip
    return out


def _envelope_figures(results: Sequence[DroneResult], run_dir: Path) -> list[EnvelopeFigures]:
    """Planned vs flown per drone, from each companion's report (issue 17); the legs as the
    leader composed them (its ``model_predictions_used``) go into every drone's figures."""
    reports: dict[int, Any] = {}
    for r in results:
        with contextlib.suppress(OSError, ValueError):
            reports[r.drone_id] = json.loads((run_dir / f"companion{r.drone_id}.json").read_text())
    composed = next(
        (
            rep["model_predictions_used"]
            for rep in reports.values()
            if isinstance(rep, dict) and rep.get("is_leader") and rep.get("model_predictions_used")
        ),
        None,
    )
    out = []
    for r in results:
        report = reports.get(r.drone_id)
        if isinstance(report, dict) and composed is not None:
            report = {**report, "model_predictions_used": composed}
        out.append(
            envelope_figures(
                r.drone_id,
                report,
                planned_leg_s=r.planned_leg_s,
                flown_leg_s=r.flown_leg_s,
                flown_max_m_s=r.max_ground_speed_m_s,
            )
        )
    return out


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # SIGTERM cleans up like Ctrl-C (every child is stopped)


def _run(args: argparse.Namespace) -> int:
    before = signal.signal(signal.SIGTERM, _interrupt), signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, _interrupt)  # also when started with SIGINT ignored (`cmd &`)
    try:
        return _runs(args)
    finally:
        signal.signal(signal.SIGTERM, before[0])
        signal.signal(signal.SIGINT, before[1])


def _runs(args: argparse.Namespace) -> int:
    say = _say(args)
    if args.arducopter is None:
        print(SKIP_LINE, flush=True)
        return 0
    binary = args.arducopter
    if not binary.is_file() or not os.access(binary, os.X_OK):
        raise ToolError(f"--arducopter {binary}: not an executable file")
    if args.defaults is not None and not args.defaults.is_file():
        raise ToolError(f"--defaults {args.defaults}: no such file")
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = (args.run_dir or (runs_dir() / f"sitl-{stamp}")).resolve()
    ok = True
    runs = [(n, k) for n in args.drones or [1] for k in range(1, args.flights + 1)]
    for n, k in runs:
        run_dir = base / f"n{n}" if args.flights == 1 else base / f"n{n}" / f"flight{k}"
        history = base / f"n{n}" / "history"  # the flights of one swarm share their history
        say(f"n={n}: flight {k} of {args.flights}: run folder {run_dir}")
        t0 = time.monotonic()
        results = asyncio.run(fly(args, n, run_dir, say, k, history))
        meta = {
            "command": " ".join([PROG, *sys.argv[1:]]),
            "arducopter": str(binary),
            "defaults": None if args.defaults is None else str(args.defaults),
            "speedup": args.speedup,
            "source": args.source,
            "destination": args.destination,
            "n_drones": n,
            "flight": k,
            "wall_s": round(time.monotonic() - t0, 1),
        }
        figs = _envelope_figures(results, run_dir)
        meta["planned_vs_flown"] = [asdict(f) for f in figs]
        (run_dir / "summary.json").write_text(
            strict_json.dumps(summary_dict(results, meta), indent=1)
        )
        head = f"n={n}" if args.flights == 1 else f"n={n} flight {k}"
        print(f"\n{head} ({run_dir / 'summary.json'})\n{format_table(results)}", flush=True)
        print(format_envelope_table(figs), flush=True)
        ok = ok and all_landed(results)
    return 0 if ok else 1


def _say(args: argparse.Namespace) -> Any:
    quiet = bool(getattr(args, "quiet", False))

    def say(text: str) -> None:
        if not quiet:
            print(f"sitl-test: {text}", file=sys.stderr, flush=True)

    return say


def _path_or_none(text: str | None) -> Path | None:
    return Path(text) if text else None


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0].strip("`"))
    p.add_argument(
        "--arducopter",
        type=Path,
        default=_path_or_none(os.environ.get("ARDUCOPTER")),
        help="the ArduCopter SITL binary (default $ARDUCOPTER; none: skip)",
    )
    p.add_argument(
        "--defaults",
        type=Path,
        default=_path_or_none(os.environ.get("SITL_DEFAULTS")),
        help="SITL defaults file, e.g. copter.parm (default $SITL_DEFAULTS)",
    )
    p.add_argument(
        "--drones",
        type=int,
        action="append",
        metavar="N",
        help="companions/instances in one run; repeat for several runs (default 1)",
    )
    p.add_argument("--speedup", type=float, default=5.0, help="SITL --speedup (5)")
    p.add_argument(
        "--first-instance",
        type=int,
        default=0,
        metavar="K",
        help="first SITL -I (TCP 5760+10K; 0), to keep clear of another SITL",
    )
    p.add_argument("--source", type=int, default=0, help="source node (0)")
    p.add_argument("--destination", type=int, default=18, help="destination node (18)")
    p.add_argument(
        "--window-end-s",
        type=float,
        default=900.0,
        help="delivery window end, mission seconds (900; the window starts at 0)",
    )
    p.add_argument(
        "--flights",
        type=int,
        default=1,
        metavar="K",
        help="fly each run K times in a row, the companions keeping one history (each flight a "
        "new request id: the earlier ones are its old history, e.g. the power curve learned; 1)",
    )
    p.add_argument("--timeout", type=float, default=300.0, help="wall seconds per run (300)")
    p.add_argument(
        "--settle-s",
        type=float,
        default=5.0,
        help="wall seconds a drone stays landed before it counts as finished (5)",
    )
    p.add_argument(
        "--progress-s", type=float, default=10.0, help="wall seconds between progress lines (10)"
    )
    p.add_argument("--run-dir", type=Path, help="run folder (default runs/sitl-<timestamp>)")
    p.add_argument(
        "--tap",
        action="store_true",
        help="relay each companion's link through a loopback tap that records its "
        "commands and the ACKs (tap<ID>.log; failing drones' reasons name them)",
    )
    add_common_options(p)
    return p  # fmt: skip


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    if any(not 1 <= n <= 10 for n in args.drones or [1]):
        error_line(prog, "--drones must be 1..10")
        return 2
    if any(not 0 <= args.first_instance <= 40 - n for n in args.drones or [1]):
        error_line(prog, "--first-instance + --drones must stay within SITL -I0..39")
        return 2
    if not 1 <= args.flights <= 10:
        error_line(prog, "--flights must be 1..10")
        return 2
    if not 0.0 < args.speedup <= 20.0 or args.timeout <= 0:
        error_line(prog, "--speedup must be in (0, 20] and --timeout positive")
        return 2
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    sys.exit(main())
