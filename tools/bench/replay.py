"""Replay throughput at ``--rate max`` next to pymavlink's raw decode on the same file, same run.

Baselines (both pymavlink 2.4.x, this process): ``mavutil.mavlink_connection(FILE).recv_match()``
until ``None`` (what scripts and MAVProxy's ``mavlogdump.py`` use), and ``MAVLink.parse_buffer`` on
the frames with the 8-byte timestamps already stripped (the bare codec). The replay figure is
``groundlink replay --rate max`` without output: tlog reading, the fleet reducer and the 1-s
samples for the report/plot. The ratio is against the *faster* baseline. A second figure feeds
the reducer synthetic traffic of N vehicles at default stream rates.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time
from collections.abc import Callable
from pathlib import Path

from companion.cli_common import output
from tools._cli import ToolError

HELP = "replay throughput (msgs/s) at --rate max vs pymavlink's raw decode on the same file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``FILE [--repeat N] [--vehicles N] [--seconds S]``."""
    parser.add_argument("file", type=Path, help="a tlog, e.g. ../shared/data/tlogs/small.tlog")
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs (default 3)")
    parser.add_argument(
        "--vehicles", type=int, default=50, help="synthetic swarm size for the reducer (0: skip)"
    )
    parser.add_argument(
        "--seconds", type=float, default=10.0, help="synthetic traffic duration (default 10 s)"
    )


def _best(fn: Callable[[], int], repeat: int) -> tuple[int, float]:
    best = float("inf")
    n = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        n = fn()
        best = min(best, time.perf_counter() - t0)
    return n, best


def run(args: argparse.Namespace) -> int:
    """Print the figures."""
    # the mavutil baseline as MAVProxy users run it: mavutil takes its wire version from the
    # environment (our own code needs none; set here, at run time, for this baseline only)
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    from companion.mavlink.dialect import mavlink2
    from groundlink.replay import ReplaySession, replay, run_max
    from groundlink.tlog import TlogCounts, iter_tlog_stream
    from groundlink.tlog_file import TlogFile

    path: Path = args.file
    if not path.is_file():
        raise ToolError(f"no such tlog: {path}")
    if args.repeat < 1:
        raise ToolError("--repeat must be at least 1")
    data = TlogFile(path)  # streamed: every pass reads the file in 1-MiB chunks
    counts = TlogCounts()
    stripped = b"".join(f.raw for f in iter_tlog_stream(data, counts))  # the codec's input
    summary = counts.frozen()

    def mavutil_decode() -> int:
        conn = mavutil.mavlink_connection(str(path))
        n = 0
        while True:
            msg = conn.recv_match()
            if msg is None:
                break
            if msg.get_type() != "BAD_DATA":
                n += 1
        conn.close()
        return n

    def codec_decode() -> int:
        mav = mavlink2.MAVLink(None)
        mav.robust_parsing = True
        n = 0
        step = 4096
        for i in range(0, len(stripped), step):
            msgs = mav.parse_buffer(stripped[i : i + step]) or []
            n += sum(1 for m in msgs if m.get_type() != "BAD_DATA")
        return n

    def ours() -> int:
        return run_max(ReplaySession(), data)

    def ours_cli() -> int:
        session = ReplaySession()
        asyncio.run(replay(session, data, rate=None))
        return session.counts.total

    output(
        f"file: {path} ({data.size_bytes} bytes, {summary.total} messages, {summary.bad_bytes} bad)"
    )
    results: dict[str, float] = {}
    for name, fn in (
        ("pymavlink mavutil recv_match", mavutil_decode),
        ("pymavlink MAVLink.parse_buffer", codec_decode),
        ("groundlink replay --rate max (core)", ours),
        ("groundlink replay --rate max (asyncio)", ours_cli),
    ):
        n, dt = _best(fn, args.repeat)
        rate = n / dt if dt > 0 else float("inf")
        results[name] = rate
        output(f"{name:42s} {n:8d} msgs  {dt * 1e3:9.1f} ms  {rate:12,.0f} msgs/s")
    baseline = max(
        results["pymavlink mavutil recv_match"], results["pymavlink MAVLink.parse_buffer"]
    )
    for name in ("groundlink replay --rate max (core)", "groundlink replay --rate max (asyncio)"):
        output(f"{name} / fastest pymavlink baseline: {results[name] / baseline:.2f}x")
    if args.vehicles > 0:
        from groundlink.fleet import FleetReducer
        from groundlink.synth import SwarmSpec, swarm_frames
        from groundlink.tlog import StreamParser

        spec = SwarmSpec(n_vehicles=args.vehicles, duration_s=args.seconds, mavlink1_every=5)
        swarm = list(swarm_frames(spec))

        datagrams = [(f.raw, f.timestamp_us) for f in swarm]

        def reduce_all() -> int:
            parser = StreamParser()
            reducer = FleetReducer()
            apply = reducer.apply
            for raw, ts_us in datagrams:  # one datagram per frame, as vehicles send them
                for f in parser.feed(raw, ts_us):
                    apply(f, ts_us * 1e-6)
            reducer.snapshot(swarm[-1].timestamp_us * 1e-6)
            return len(datagrams)

        n, dt = _best(reduce_all, args.repeat)
        offered = n / args.seconds
        output(
            f"monitor ingest (parse + reducer), {args.vehicles} vehicles x {args.seconds:g} s "
            f"synthetic traffic: {n} msgs ({offered:,.0f} msgs/s offered) handled at "
            f"{n / dt:,.0f} msgs/s = {n / dt / offered:.0f}x real time"
        )
    return 0
