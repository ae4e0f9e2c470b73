"""The soak: deliveries back to back with memory and CPU sampled; is either growing per run?

    python -m tools.chaos soak [--runs 20] [--live] [--speedup 30] [--every 2]

In memory (default): the demo's delivery ``--runs`` times in this one process (the companion
cores, vehicles and histories a long-running companion would hold), its RSS sampled every
``--every`` s by a thread and its CPU time per run. ``--live``: ``python -m tools.demo`` run
after run (real ``sitl-mock`` and ``companion run`` processes at ``--speedup``), every
companion's RSS (``/proc/PID/status`` VmRSS) and CPU (``/proc/PID/stat`` utime + stime) sampled
every ``--every`` s. Prints per-run figures, the least-squares slopes of RSS (MB/run) and CPU
(s/run) and a verdict: flat when |RSS slope| < 1 MB/run and |CPU slope| < 5 % of the mean CPU.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

from companion.cli_common import add_common_options, error_line, setup_logging
from tools._cli import run_guarded
from tools.chaos.procstat import children, cmdline, least_squares_slope, sample

PROG = "python -m tools.chaos soak"
RSS_FLAT_MB_RUN = 1.0
"""|RSS slope| below this (MB per run) is flat."""
CPU_FLAT_FRACTION = 0.05
"""|CPU slope| below this fraction of the mean CPU per run is flat."""


@dataclass(frozen=True)
class RunFigures:
    """One delivery of the soak."""

    run: int
    ok: bool
    rss_mb: float
    """In memory: this process's peak RSS in the run; live: the companions' mean peak RSS."""
    cpu_s: float
    """In memory: this process's CPU in the run; live: the companions' total CPU."""
    wall_s: float


def _in_memory(run: int, every_s: float) -> RunFigures:
    from tools.chaos.faults import matrix
    from tools.chaos.run import run_one

    me = os.getpid()
    peak = [0.0]
    stop = threading.Event()

    def watch() -> None:
        while not stop.wait(every_s):
            s = sample(me)
            if s is not None:
                peak[0] = max(peak[0], s.rss_mb)

    before = sample(me)
    t = threading.Thread(target=watch, daemon=True)
    t.start()
    t0 = time.monotonic()
    o = run_one(matrix()[0])
    stop.set()
    t.join()
    after = sample(me)
    assert before is not None and after is not None
    return RunFigures(
        run, o.delivered == "yes" and o.on_time, max(peak[0], after.rss_mb),
        after.cpu_s - before.cpu_s, time.monotonic() - t0,
    )  # fmt: skip


def _live(run: int, every_s: float, speedup: float, offset: int) -> RunFigures:
    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        argv = [sys.executable, "-m", "tools.demo", "-q", "--speedup", str(speedup),
                "--port-offset", str(offset), "--run-dir", tmp]  # fmt: skip
        t0 = time.monotonic()
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        peak: dict[int, float] = {}
        cpu: dict[int, float] = {}
        while p.poll() is None:
            for pid in children(p.pid):
                cl = cmdline(pid)
                if "companion.cli" in cl and "run" in cl:
                    s = sample(pid)
                    if s is not None:
                        peak[pid] = max(peak.get(pid, 0.0), s.rss_mb)
                        cpu[pid] = s.cpu_s
            time.sleep(every_s)
        wall = time.monotonic() - t0
    rss = sum(peak.values()) / len(peak) if peak else 0.0
    return RunFigures(run, p.returncode == 0, rss, sum(cpu.values()), wall)


def _run(args: argparse.Namespace) -> int:
    figs: list[RunFigures] = []
    mode = "live processes" if args.live else "in memory (one process)"
    print(f"soak: {args.runs} deliveries back to back, {mode}, sampled every {args.every} s")
    print("run  ok   rss_mb  cpu_s   wall_s")
    for i in range(1, args.runs + 1):
        if args.live:
            f = _live(i, args.every, args.speedup, args.port_offset)
        else:
            f = _in_memory(i, args.every)
        figs.append(f)
        print(f"{f.run:<4} {'yes' if f.ok else 'NO':<4} {f.rss_mb:7.1f} {f.cpu_s:6.1f} "
              f"{f.wall_s:8.1f}", flush=True)  # fmt: skip
    rss_slope = least_squares_slope([f.rss_mb for f in figs])
    cpu_slope = least_squares_slope([f.cpu_s for f in figs])
    mean_cpu = sum(f.cpu_s for f in figs) / len(figs)
    rss_flat = abs(rss_slope) < RSS_FLAT_MB_RUN
    cpu_flat = abs(cpu_slope) < CPU_FLAT_FRACTION * max(mean_cpu, 1e-9)
    print(f"RSS slope {rss_slope:+.3f} MB/run ({'flat' if rss_flat else 'GROWING'}: "
          f"threshold {RSS_FLAT_MB_RUN} MB/run)")  # fmt: skip
    print(f"CPU slope {cpu_slope:+.3f} s/run ({'flat' if cpu_flat else 'GROWING'}: threshold "
          f"{CPU_FLAT_FRACTION:.0%} of the mean {mean_cpu:.1f} s/run)")  # fmt: skip
    print(f"deliveries ok: {sum(f.ok for f in figs)}/{len(figs)}")
    print(f"verdict: {'flat' if rss_flat and cpu_flat else 'not flat'}")
    return 0


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=20, help="deliveries (20)")
    p.add_argument("--every", type=float, default=2.0, help="sampling period in s (2)")
    p.add_argument("--live", action="store_true", help="live processes (tools.demo) per run")
    p.add_argument("--speedup", type=float, default=30.0, help="live: mock speed-up (30)")
    p.add_argument("--port-offset", type=int, default=31000, help="live: port offset (31000)")
    add_common_options(p)
    return p


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    if args.runs < 2 or args.every <= 0 or not 0 < args.speedup <= 100:
        error_line(prog, "--runs must be at least 2, --every positive, --speedup in (0, 100]")
        return 2
    return run_guarded(lambda: _run(args), prog)
