"""Companion figures: telemetry-to-feature latency, federated round time, CPU and memory.

1. Telemetry -> feature latency: datagrams of a flying mock vehicle (the sans-IO core, no
   sockets) go through the companion's receive path exactly as live (MavlinkEndpoint.feed ->
   VehicleView -> FeatureWindow.add -> predictor); printed: the wall time from a datagram's
   arrival to its 1-s feature vector (and prediction) being ready, p50/p99 over the datagrams
   that completed a vector, and the per-datagram cost of all others.
2. Federated round time for N drones (5) on loopback UDP (the real PeerLink/RoundNode edges,
   the shipped predictor's weights), with 0 % and 30 % datagram loss (plus 10 % duplication and
   reordering by up to 20 ms in the lossy case): p50/p90/max from the leader's start to the
   aggregate, and how many rounds completed.
3. One companion's CPU time, CPU share of the wall time and peak memory during the live demo
   (``python -m tools.demo``, run here unless ``--demo-run DIR`` points at a finished run or
   ``--skip-demo``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from companion.cli_common import output
from companion.paths import runs_dir
from tools._cli import ToolError

HELP = "companion: telemetry-to-feature latency, federated round time (0/30 % loss), CPU/memory"

REPO = Path(__file__).resolve().parents[2]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m tools.bench companion``."""
    parser.add_argument("--sim-seconds", type=float, default=120.0,
                        help="simulated seconds of telemetry, latency bench (120)")  # fmt: skip
    parser.add_argument("--drones", type=int, default=5, help="swarm size for rounds (5)")
    parser.add_argument("--rounds", type=int, default=10, help="rounds per loss rate (10)")
    parser.add_argument("--loss", default="0,0.3", help="loss rates to measure (0,0.3)")
    parser.add_argument("--demo-run", type=Path, metavar="DIR",
                        help="read CPU/memory from this finished demo run folder")  # fmt: skip
    parser.add_argument("--skip-demo", action="store_true", help="do not run the demo (part 3)")


# ----------------------------------------------------------------------------- part 1
def latency_bench(sim_seconds: float) -> dict[str, float]:
    """Receive-path latency over telemetry of a cruising mock vehicle."""
    from companion.app.vehicle import VehicleView
    from companion.core.skyway import default_network
    from companion.features.window import FeatureWindow
    from companion.link.codec import EndpointConfig, MavlinkEndpoint, MessageReceived
    from companion.predict.predictor import load_default_predictor
    from sitl_mock.scenario import DroneSpec, SoftFailureSpec
    from sitl_mock.vehicle import Vehicle, VehicleConfig
    from sitl_mock.world import World

    net = default_network()
    n0 = net.node(0)
    spec = DroneSpec(1, 0.5, soft_failure=SoftFailureSpec(sim_seconds / 2, 1.5))
    v = Vehicle(
        VehicleConfig(1, home_lat_deg=n0.lat_deg, home_lon_deg=n0.lon_deg, spec=spec),
        World(net),
        epoch_unix_s=1.7e9,
    )
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1))
    view = VehicleView()
    window = FeatureWindow(origin_s=0.0)
    model = load_default_predictor()
    # take off and cruise with raw commands (as the companion's pilot would)
    from companion.link import commands as cmds

    t = 0.0
    for spec_c in (cmds.arm(), cmds.takeoff(30.0)):
        ep.send_command(spec_c, t)
        for d in ep.datagrams_to_send(t):
            v.receive(d, t)
    emit_lat: list[float] = []
    other: list[float] = []
    sent_goto = False
    while t < sim_seconds:
        t += 0.05
        v.step(t)
        if not sent_goto and t > 15.0:
            n1 = net.node(2)
            ep.send_command(cmds.reposition(n1.lat_deg, n1.lon_deg, 30.0), t)
            sent_goto = True
        for d in ep.datagrams_to_send(t):
            v.receive(d, t)
        for d in v.datagrams_to_send(t):
            t0 = time.perf_counter()
            vectors = []
            for ev in ep.feed(d, t):
                if isinstance(ev, MessageReceived):
                    view.on_message(ev.message, ev.compid)
                    vectors += window.add(ev.message, t)
            if vectors:
                model.predict(vectors[-1:])
                emit_lat.append(time.perf_counter() - t0)
            else:
                other.append(time.perf_counter() - t0)
    if not emit_lat:
        raise ToolError("no feature vector was produced")
    return {
        "vectors": float(len(emit_lat)),
        "datagrams": float(len(emit_lat) + len(other)),
        "emit_p50_ms": 1e3 * float(np.percentile(emit_lat, 50)),
        "emit_p99_ms": 1e3 * float(np.percentile(emit_lat, 99)),
        "other_p50_ms": 1e3 * float(np.percentile(other, 50)) if other else 0.0,
        "other_p99_ms": 1e3 * float(np.percentile(other, 99)) if other else 0.0,
    }


# ----------------------------------------------------------------------------- part 2
class LossyTransport:
    """Wraps a datagram transport: drops, duplicates and delays outgoing datagrams."""

    def __init__(self, inner: Any, loop: asyncio.AbstractEventLoop, loss: float, seed: int):
        self.inner = inner
        self.loop = loop
        self.loss = loss
        self.rng = random.Random(seed)
        self.sent = 0
        self.dropped = 0

    def sendto(self, data: bytes, addr: Any = None) -> None:
        """Maybe send (once, twice, late)."""
        self.sent += 1
        if self.loss <= 0.0:
            self.inner.sendto(data, addr)
            return
        if self.rng.random() < self.loss:
            self.dropped += 1
            return
        copies = 2 if self.rng.random() < 0.1 else 1
        for _ in range(copies):
            delay = self.rng.uniform(0.0, 0.02)
            self.loop.call_later(delay, self._send, data, addr)

    def _send(self, data: bytes, addr: Any) -> None:
        if not self.inner.is_closing():
            self.inner.sendto(data, addr)

    def is_closing(self) -> bool:
        """As the wrapped transport."""
        return bool(self.inner.is_closing())

    def close(self) -> None:
        """Close the wrapped transport."""
        self.inner.close()

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        """As the wrapped transport."""
        return self.inner.get_extra_info(name, default)


async def round_bench(
    n: int, rounds: int, loss: float, seed: int = 1, timeout_s: float = 60.0
) -> dict[str, Any]:
    """Federated rounds of ``n`` nodes on loopback UDP with ``loss``."""
    from companion.fl.round import (
        RoundCompleted,
        RoundConfig,
        RoundEvent,
        RoundFailed,
        RoundNode,
        TrainRequested,
        fedavg,
    )
    from companion.io.peer_udp import PeerLink
    from companion.predict.predictor import load_default_predictor

    loop = asyncio.get_running_loop()
    weights = [w.astype(np.float32) for w in load_default_predictor().get_weights()]
    key = bytes(range(32))
    ids = tuple(range(1, n + 1))
    links: dict[int, PeerLink] = {}
    results: list[Any] = []
    failures: list[Any] = []
    sent: dict[tuple[int, int], tuple[list[np.ndarray], int]] = {}
    lossy: list[LossyTransport] = []
    rng = np.random.default_rng(seed)

    def handler(me: int) -> Any:
        def on_event(ev: RoundEvent) -> None:
            if isinstance(ev, TrainRequested):
                mine = [w + rng.normal(0, 0.01, w.shape).astype(np.float32) for w in ev.weights]
                ns = 100 + me
                sent[(ev.round_no, me)] = (mine, ns)
                links[me].submit_update(mine, ns, round_no=ev.round_no)
            elif isinstance(ev, RoundCompleted):
                results.append(ev.result)
            elif isinstance(ev, RoundFailed):
                failures.append(ev)

        return on_event

    for i in ids:
        node = RoundNode(
            RoundConfig(
                node_id=i,
                peers=ids,
                swarm_id=42,
                key=key,
                counter_start=time.time_ns() // 1000,
                round_deadline_s=8.0,
                resend_interval_s=0.3,
                max_resends=6,
                join_wait_s=0.5,
            ),
            weights,
        )
        links[i] = PeerLink(node, ("127.0.0.1", 0), {}, handler(i))
    try:
        for link in links.values():
            await link.start()
        for i, link in links.items():
            for j, other in links.items():
                if i != j and other.local_address is not None:
                    link.set_peer_address(j, other.local_address)
            lt = LossyTransport(link._transport, loop, loss, seed + i)
            link._transport = lt  # type: ignore[assignment]
            lossy.append(lt)
        end = loop.time() + timeout_s
        while not links[1].node.is_leader:
            if loop.time() > end:
                raise ToolError("no leader elected")
            await asyncio.sleep(0.05)
        correct = 0
        for _ in range(rounds):
            before = len(results) + len(failures)
            links[1].start_round()
            while len(results) + len(failures) == before:
                if loop.time() > end:
                    raise ToolError("rounds did not finish in time")
                await asyncio.sleep(0.005)
            if len(results) > before - len(failures) and results:
                r = results[-1]
                expect = fedavg([sent[(r.round_no, p)] for p in r.participants])
                if all(
                    np.allclose(a, b, atol=1e-6) for a, b in zip(expect, r.weights, strict=True)
                ):
                    correct += 1
            await asyncio.sleep(0.05)
    finally:
        for link in links.values():
            await link.close()
    dur = [r.duration_s for r in results]
    return {
        "loss": loss,
        "completed": len(results),
        "failed": len(failures),
        "correct_aggregate": correct,
        "p50_ms": 1e3 * statistics.median(dur) if dur else None,
        "p90_ms": 1e3 * float(np.percentile(dur, 90)) if dur else None,
        "max_ms": 1e3 * max(dur) if dur else None,
        "full_participation": sum(1 for r in results if len(r.participants) == n),
        "datagrams": sum(lt.sent for lt in lossy),
        "dropped": sum(lt.dropped for lt in lossy),
    }


# ----------------------------------------------------------------------------- part 3
def demo_usage(run_dir: Path) -> dict[str, Any]:
    """CPU and memory of each companion in a finished demo run."""
    rep_path = run_dir / "report.json"
    if not rep_path.is_file():
        raise ToolError(f"{run_dir}: no report.json (not a finished demo run)")
    rep = json.loads(rep_path.read_text())
    wall = float(rep["meta"].get("wall_s") or 0.0)
    rows = []
    for d in rep.get("drones", []):
        if d.get("cpu_s") is not None:
            rows.append((d["drone"], float(d["cpu_s"]), float(d["max_rss_mb"])))
    if not rows:
        raise ToolError(f"{run_dir}: no companion CPU figures in the report")
    return {"wall_s": wall, "companions": rows, "speedup": rep["meta"].get("speedup")}


def run(args: argparse.Namespace) -> int:
    """Print the three figures."""
    try:
        losses = [float(x) for x in args.loss.split(",") if x.strip()]
    except ValueError:
        raise ToolError(f"--loss must be comma-separated numbers, got {args.loss!r}") from None
    if any(not 0.0 <= x < 1.0 for x in losses) or not losses:
        raise ToolError("--loss values must be in [0, 1)")
    if args.drones < 2 or args.rounds < 1 or args.sim_seconds < 10:
        raise ToolError("--drones must be >= 2, --rounds >= 1, --sim-seconds >= 10")
    output("1. telemetry -> feature latency (receive path: decode, view, 1-s window, predictor)")
    lat = latency_bench(args.sim_seconds)
    output(f"   {lat['datagrams']:.0f} datagrams, {lat['vectors']:.0f} feature vectors")
    output(f"   datagram -> feature vector + prediction: p50 {lat['emit_p50_ms']:.3f} ms, "
           f"p99 {lat['emit_p99_ms']:.3f} ms")  # fmt: skip
    output(
        f"   other datagrams: p50 {lat['other_p50_ms']:.3f} ms, p99 {lat['other_p99_ms']:.3f} ms"
    )
    output(f"2. federated round time, {args.drones} drones on loopback UDP "
           f"(shipped predictor weights)")  # fmt: skip
    for loss in losses:
        r = asyncio.run(round_bench(args.drones, args.rounds, loss))
        extra = " (+10 % duplicated, reordered <= 20 ms)" if loss > 0 else ""
        p50 = "-" if r["p50_ms"] is None else f"{r['p50_ms']:.1f}"
        p90 = "-" if r["p90_ms"] is None else f"{r['p90_ms']:.1f}"
        mx = "-" if r["max_ms"] is None else f"{r['max_ms']:.1f}"
        output(f"   loss {loss:.0%}{extra}: {r['completed']}/{args.rounds} rounds completed "
               f"({r['full_participation']} with every drone, {r['correct_aggregate']} with the "
               f"exact FedAvg of what arrived); p50 {p50} ms, p90 {p90} ms, max {mx} ms; "
               f"{r['dropped']}/{r['datagrams']} datagrams dropped")  # fmt: skip
    output("3. one companion's CPU and memory during the live demo")
    run_dir = args.demo_run
    if run_dir is None and not args.skip_demo:
        run_dir = runs_dir() / time.strftime("bench-%Y%m%d-%H%M%S")
        output(f"   running python -m tools.demo --run-dir {run_dir} ...")
        p = subprocess.run(
            [sys.executable, "-m", "tools.demo", "--run-dir", str(run_dir)],
            capture_output=True, text=True, cwd=REPO, timeout=400,
        )  # fmt: skip
        if p.returncode != 0:
            tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["?"]
            raise ToolError(f"the demo failed: {tail[0]}")
    if run_dir is None:
        output("   skipped (--skip-demo)")
        return 0
    u = demo_usage(run_dir)
    wall = u["wall_s"]
    for drone, cpu, rss in u["companions"]:
        share = (
            f", {100.0 * cpu / wall:.0f} % of one core over the {wall:.0f} s run" if wall else ""
        )
        output(f"   companion {drone}: CPU {cpu:.1f} s{share}; peak RSS {rss:.0f} MB")
    return 0
