"""``groundlink``: the ground station: monitor a swarm live, record tlogs, replay recorded tlogs."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import math
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from companion.cli_common import (
    add_common_options,
    after_broken_pipe,
    error_line,
    setup_logging,
)
from companion.cli_errors import bind_problem, dir_problem
from groundlink.fleet import FleetReducer, FleetState
from groundlink.link import EndpointError, parse_endpoint

if TYPE_CHECKING:
    from groundlink.replay import ReplaySession

DEFAULT_LISTEN = "udpin:0.0.0.0:14550"


class CliError(Exception):
    """A one-line user error (printed without a traceback, exit code 2)."""


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return value


def parse_rate(text: str) -> float | None:
    """``--rate``: ``max`` (``None``: as fast as possible) or a positive, finite multiple of real
    time; raises :class:`CliError` (one line) otherwise."""
    if text.strip().lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise CliError(f"--rate must be max or a positive number (x real time), got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    parser = argparse.ArgumentParser(
        prog="groundlink",
        description="Ground station: monitor a swarm live, record tlogs, replay recorded tlogs.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    mon = sub.add_parser(
        "monitor",
        help="live terminal view of every system on a MAVLink link",
        description=(
            "Ground view: one row per vehicle (battery, GPS, health, mission progress, "
            "prediction, alerts), the selected vehicle's detail and the message log; r / l "
            "send RTL / LAND to the selected vehicle after confirmation. --replay watches a "
            "tlog instead (commands disabled)."
        ),
    )
    mon.add_argument(
        "--listen", default=DEFAULT_LISTEN, help=f"connection string (default {DEFAULT_LISTEN})"
    )
    mon.add_argument("--plain", action="store_true", help="print a compact text view every second")
    mon.add_argument("--duration", type=_positive, metavar="S", help="stop after S seconds")
    mon.add_argument(
        "--replay", type=Path, metavar="FILE.tlog", help="watch a recorded tlog instead of a link"
    )
    mon.add_argument(
        "--rate",
        default="1",
        help="with --replay: max or a positive multiple of real time (default 1)",
    )

    rec = sub.add_parser(
        "record",
        help="write a MAVLink link to a standard tlog",
        description="Record every valid frame with its arrival time (standard tlog).",
    )
    rec.add_argument("--listen", required=True, help="connection string, e.g. udpin:0.0.0.0:14550")
    rec.add_argument("--out", required=True, type=Path, metavar="FILE.tlog", help="tlog to write")
    rec.add_argument("--duration", type=_positive, metavar="S", help="stop after S seconds")

    rep = sub.add_parser(
        "replay",
        help="replay a recorded tlog through the monitor's state, report and plot it",
        description=(
            "Replay a tlog (QGroundControl, MAVProxy, Mission Planner or our own) through the "
            "same reducer as the monitor; optionally forward it, predict, report and plot. "
            "With only --report/--plot it runs as fast as possible with a progress bar on "
            "stderr; with --forward or the view shown it plays in real time unless --rate says "
            "otherwise."
        ),
    )
    rep.add_argument("file", type=Path, metavar="FILE.tlog")
    rep.add_argument(
        "--rate",
        metavar="X|max",
        help=(
            "playback speed: a positive multiple of real time (1, 10, 0.5 ...) or max (as fast "
            "as possible); default max, or 1 with --forward or when the view is shown"
        ),
    )
    rep.add_argument("--forward", metavar="URL", help="re-send the frames, e.g. udpout:HOST:PORT")
    rep.add_argument(
        "--predict", action="store_true", help="run the companion's feature pipeline + predictor"
    )
    rep.add_argument("--report", type=Path, metavar="OUT.json", help="write the report JSON")
    rep.add_argument("--plot", type=Path, metavar="OUT.png", help="write the plot PNG")
    rep.add_argument(
        "--show", action="store_true", help="show the monitor view even with --report/--plot"
    )
    rep.add_argument("--plain", action="store_true", help="show the view as plain text")
    rep.add_argument(
        "--no-progress", action="store_true", help="no progress bar on stderr (also with -q)"
    )
    add_common_options(parser)
    return parser


def _print_state(state: FleetState) -> None:
    from groundlink.monitor.view import render_plain

    print(render_plain(state), flush=True)
    print(flush=True)


class _PlainPrinter:
    """--plain for the monitor: the view, then only the log lines not printed before."""

    def __init__(self) -> None:
        self.log_seq = 0

    def __call__(self, state: FleetState) -> None:
        from groundlink.monitor.view import render_plain

        print(render_plain(state, log_after=self.log_seq), flush=True)
        print(flush=True)
        if state.log:
            self.log_seq = state.log[-1].seq


def _use_tui(plain: bool) -> bool:
    if plain:
        return False
    if not sys.stdout.isatty():
        logging.getLogger("groundlink").info("stdout is not a terminal, using --plain")
        return False
    return True


async def _monitor_plain(listen: str, duration_s: float | None) -> int:
    from groundlink.link import open_link
    from groundlink.monitor.live import pump

    link = await open_link(parse_endpoint(listen))
    host, port = link.local_address
    logging.getLogger("groundlink.monitor").info("listening on %s:%s", host, port)
    reducer = FleetReducer()
    stop = asyncio.Event()
    task = asyncio.create_task(pump(link, reducer, stop=stop))
    loop = asyncio.get_running_loop()
    start = loop.time()
    show = _PlainPrinter()
    try:
        while duration_s is None or loop.time() - start < duration_s:
            wait = 1.0 if duration_s is None else min(1.0, duration_s - (loop.time() - start))
            await asyncio.sleep(max(0.0, wait))
            show(reducer.snapshot(time.time()))
    finally:
        stop.set()
        await task
        await link.close()
    return 0


def _monitor_replay(args: argparse.Namespace) -> int:
    from groundlink.replay import ReplaySession, replay
    from groundlink.tlog_file import TlogFile

    path: Path = args.replay
    if not path.is_file():
        raise CliError(f"no such tlog: {path}")
    data = TlogFile(path)
    rate = parse_rate(args.rate)
    session = ReplaySession()
    if not _use_tui(args.plain):
        show = _PlainPrinter()
        asyncio.run(replay(session, data, rate=rate, display=show, display_period_s=1.0))
        show(session.state())
        _refuse_frameless(path, session)
        return 0
    from groundlink.monitor.app import MonitorApp

    async def source() -> None:
        await replay(session, data, rate=rate)

    app = MonitorApp(
        session.reducer,
        source=source,
        state_fn=session.state,
        duration_s=args.duration,
        commands_off="replay: commands disabled",
    )
    app.title = f"groundlink monitor: replay {path.name}"
    app.run()
    if app.source_error is not None:
        err = app.source_error
        problem = bind_problem(err) if isinstance(err, OSError) else None
        raise CliError(f"--listen {args.listen} {problem}" if problem else str(err))
    _refuse_frameless(path, session)
    return 0


def _refuse_frameless(path: Path, session: ReplaySession) -> None:
    """Raise the one-line error for a file that held no tlog frame (after the scan)."""
    summary = session.counts.frozen()
    if summary.known_total == 0:
        raise CliError(f"{path}: no tlog frames found ({summary.bytes_read} bytes scanned)")


@contextlib.contextmanager
def _naming_listen(listen: str) -> Iterator[None]:
    """Turn a failed bind into ``--listen udpin:H:P is already in use`` (one line)."""
    try:
        yield
    except OSError as exc:
        problem = bind_problem(exc)
        if problem is None:
            raise
        raise CliError(f"--listen {listen} {problem}") from None


def _run_monitor(args: argparse.Namespace) -> int:
    if args.replay is not None:
        return _monitor_replay(args)
    endpoint = parse_endpoint(args.listen)
    if endpoint.scheme == "udpout":
        raise CliError("--listen needs udpin:, tcp: or tcpin: (udpout only sends)")
    if not _use_tui(args.plain):
        with _naming_listen(args.listen):
            return asyncio.run(_monitor_plain(args.listen, args.duration))
    from groundlink.link import open_link
    from groundlink.monitor.app import MonitorApp
    from groundlink.monitor.live import LiveCommander, pump

    reducer = FleetReducer()

    async def source() -> None:
        link = await open_link(endpoint)
        commander = LiveCommander(link, reducer)
        app.attach_commander(commander)
        try:
            await pump(link, reducer, observers=(commander.on_frame,))
        finally:
            app.attach_commander(None)
            await link.close()

    app = MonitorApp(
        reducer, source=source, duration_s=args.duration, commands_off="link not open yet"
    )
    app.run()
    if app.source_error is not None:
        err = app.source_error
        problem = bind_problem(err) if isinstance(err, OSError) else None
        raise CliError(f"--listen {args.listen} {problem}" if problem else str(err))
    return 0


def _run_record(args: argparse.Namespace) -> int:
    import logging

    from companion.cli_common import progress_enabled
    from groundlink.record import log_ready, record

    log = logging.getLogger("groundlink.record")
    endpoint = parse_endpoint(args.listen)
    problem = dir_problem("--out", args.out.parent)
    if problem is not None:
        raise CliError(problem)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with _naming_listen(args.listen):
        result = asyncio.run(
            record(
                endpoint,
                args.out,
                duration_s=args.duration,
                on_ready=log_ready("listening"),
                progress=log.info if progress_enabled() else None,
            )
        )
    log.info(
        "%d frames (%d bytes, %d bad bytes dropped) in %.1f s -> %s",
        result.frames, result.bytes_written, result.bad_bytes, result.duration_s, result.path,
    )  # fmt: skip
    return 0


def _run_replay(args: argparse.Namespace) -> int:
    from companion.cli_progress import progress
    from groundlink.replay import ReplaySession, replay, write_plot, write_report
    from groundlink.tlog_file import TlogFile

    rate_given = parse_rate(args.rate) if args.rate is not None else None
    path: Path = args.file
    if not path.is_file():
        raise CliError(f"no such tlog: {path}")
    data = TlogFile(path)
    forward = parse_endpoint(args.forward) if args.forward else None
    if forward is not None and forward.scheme not in ("udpout", "tcp"):
        raise CliError("--forward needs udpout:HOST:PORT or tcp:HOST:PORT")
    predictor = None
    if args.predict:
        from groundlink.predict import load_companion_predictor

        logging.getLogger("groundlink.replay").info("loading the predictor ...")
        predictor = load_companion_predictor()
    session = ReplaySession(predictor=predictor)
    show = args.show or (args.report is None and args.plot is None)
    # Real time only when someone watches (the view) or listens (--forward); else max.
    rate = rate_given if args.rate is not None else (1.0 if show or forward else None)
    started = time.monotonic()

    if show and _use_tui(args.plain):
        from groundlink.monitor.app import MonitorApp

        async def source() -> None:
            await replay(session, data, rate=rate, forward=forward)

        app = MonitorApp(session.reducer, source=source, state_fn=session.state)
        app.run()
        if app.source_error is not None:
            raise CliError(str(app.source_error))
        wall_s = time.monotonic() - started
    else:
        from companion.cli_common import progress_enabled

        quiet = args.no_progress or not progress_enabled()
        with progress(
            data.size_bytes, f"replay {path.name}", unit="B", enabled=not show and not quiet
        ) as advance:
            done = [0]

            def on_progress(n: int) -> None:
                advance(n - done[0])
                done[0] = n

            wall_s = asyncio.run(
                replay(
                    session,
                    data,
                    rate=rate,
                    forward=forward,
                    display=_print_state if show else None,
                    display_period_s=1.0,
                    progress=on_progress,
                )
            )
    _refuse_frameless(path, session)
    report = session.report(source=str(path), wall_s=wall_s)
    if predictor is not None:
        from companion.mavlink.names import OOD_WARN_Z

        for line in session.domain_warnings(OOD_WARN_Z):  # one line per system, on stderr
            logging.getLogger("groundlink.replay").warning("%s", line)
    if args.report is not None:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        write_report(report, args.report)
    if args.plot is not None:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        write_plot(session, args.plot, title=path.name)
    m = report["messages"]
    pace = "max" if rate is None else f"{rate:g}x"
    logging.getLogger("groundlink.replay").info(
        f"{m['total']} messages, {len(m['by_type'])} types, "
        f"{m['bad_bytes']} bad bytes, {report['duration_s']:.1f} s of log in {wall_s:.2f} s "
        f"(rate {pace})"
        + (f"; report -> {args.report}" if args.report else "")
        + (f"; plot -> {args.plot}" if args.plot else "")
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    setup_logging(args)
    handlers = {"monitor": _run_monitor, "record": _run_record, "replay": _run_replay}
    prog = f"groundlink {args.command}"
    from groundlink.predict import PredictUnavailableError

    try:
        return handlers[args.command](args)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return after_broken_pipe()
    except (CliError, EndpointError, PredictUnavailableError, OSError, ValueError) as exc:
        error_line(prog, exc)
        return 2


if __name__ == "__main__":
    with contextlib.suppress(BrokenPipeError):
        sys.exit(main())
