"""Mock-vehicle throughput: simulated steps/s and MAVLink messages/s, and a swarm's CPU share.

Part 1 runs the sans-IO vehicle core (physics, energy model, telemetry encoding; no sockets) for
1, 5 and 20 vehicles in cruise and reports physics steps and messages produced per wall second.
Part 2 runs the real asyncio UDP swarm (5 vehicles at --speedup 20 by default, all flying) for a
few wall seconds and reports the CPU time it took per wall second (on one core), and the speed-up
it actually achieved.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import time

from companion.cli_common import output
from companion.core.skyway import default_network, offset_deg
from companion.mavlink.dialect import mavlink2
from sitl_mock.scenario import Scenario
from sitl_mock.server import Swarm, SwarmConfig
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World
from tools._cli import ToolError

HELP = "mock vehicle: simulated steps/s, MAVLink messages/s, CPU share of a swarm"

M = mavlink2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m tools.bench mock``."""
    parser.add_argument("--sizes", default="1,5,20", help="swarm sizes for the core bench")
    parser.add_argument("--sim-seconds", type=float, default=60.0,
                        help="simulated seconds per core run (60)")  # fmt: skip
    parser.add_argument("--repeat", type=int, default=3,
                        help="core runs per size; the best is printed (3)")  # fmt: skip
    parser.add_argument("--swarm", type=int, default=5, help="vehicles in the UDP swarm run (5)")
    parser.add_argument("--speedup", type=float, default=20.0, help="UDP swarm speed-up (20)")
    parser.add_argument("--wall-seconds", type=float, default=5.0,
                        help="wall seconds of the UDP swarm run (5)")  # fmt: skip


def _launch(vehicle: Vehicle, now_s: float) -> None:
    """Arm, take off and send the vehicle 3 km north-east, as a ground station would."""
    gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
    lat, lon = offset_deg(vehicle.home_lat_deg, vehicle.home_lon_deg, 2000.0, 2000.0)
    frames = [
        M.MAVLink_command_long_message(vehicle.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(vehicle.sysid, 1, 22, 0, 0, 0, 0, 0, 0, 0, 30),
    ]
    for f in frames:
        vehicle.receive(bytes(f.pack(gcs)), now_s)
    vehicle.step(now_s + 12.0)
    vehicle.receive(
        bytes(
            M.MAVLink_command_int_message(
                vehicle.sysid, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 192, 0, 0,
                15.0, 1, 0, float("nan"), round(lat * 1e7), round(lon * 1e7), 40.0,
            ).pack(gcs)
        ),
        now_s + 12.0,
    )  # fmt: skip


def bench_core(n: int, sim_seconds: float) -> tuple[float, float]:
    """(physics steps per wall second, messages per wall second) for ``n`` vehicles."""
    world = World(default_network())
    node = world.network.node(0)
    vehicles = []
    for i in range(1, n + 1):
        lat, lon = offset_deg(node.lat_deg, node.lon_deg, 3.0 * i, 0.0)
        v = Vehicle(VehicleConfig(sysid=i, home_lat_deg=lat, home_lon_deg=lon), world, 1.7e9)
        _launch(v, 0.0)
        v.datagrams_to_send(12.0)
        vehicles.append(v)
    steps0 = sum(v.stats.physics_steps for v in vehicles)
    msgs0 = sum(v.stats.messages_out for v in vehicles)
    t = 12.0
    start = time.perf_counter()
    while t < 12.0 + sim_seconds:
        t += 0.1
        for v in vehicles:
            v.datagrams_to_send(t)
    wall = time.perf_counter() - start
    steps = sum(v.stats.physics_steps for v in vehicles) - steps0
    msgs = sum(v.stats.messages_out for v in vehicles) - msgs0
    return steps / wall, msgs / wall


async def bench_swarm(n: int, speedup: float, wall_seconds: float) -> tuple[float, float, int]:
    """(CPU seconds per wall second, achieved speed-up, messages sent) of a UDP swarm."""
    sinks = []
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sinks.append(sink)
    base = int(sink.getsockname()[1])
    swarm = Swarm(
        SwarmConfig(
            count=n,
            network=default_network(),
            scenario=Scenario(),
            speedup=speedup,
            base_port=base,
            gcs=("127.0.0.1", base),
        )
    )
    await swarm.start()
    for v in swarm.vehicles:
        _launch(v, swarm.clock.now())
    sim0 = swarm.clock.now()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    task = asyncio.create_task(swarm.run())
    await asyncio.sleep(wall_seconds)
    swarm.stop()
    await task
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    sim = swarm.clock.now() - sim0
    for s in sinks:
        s.close()
    return cpu / wall, sim / wall, sum(v.stats.messages_out for v in swarm.vehicles)


def run(args: argparse.Namespace) -> int:
    """Print the figures."""
    try:
        sizes = [int(x) for x in str(args.sizes).split(",") if x.strip()]
    except ValueError:
        raise ToolError(f"--sizes must be comma-separated integers, got {args.sizes!r}") from None
    if not sizes or any(not 1 <= s <= 255 for s in sizes):
        raise ToolError("--sizes must list swarm sizes in 1..255")
    if not 0 < args.speedup <= 1000 or not args.wall_seconds > 0 or not args.sim_seconds > 0:
        raise ToolError("--speedup, --wall-seconds and --sim-seconds must be positive")
    output(f"sans-IO vehicle core, {args.sim_seconds:g} simulated s in cruise (physics at 20 Hz), "
           f"best of {max(1, args.repeat)}:")  # fmt: skip
    for n in sizes:
        steps, msgs = max(bench_core(n, args.sim_seconds) for _ in range(max(1, args.repeat)))
        output(
            f"  {n:3d} vehicle(s): {steps:10.0f} simulated steps/s  {msgs:10.0f} MAVLink messages/s"
            f"  (the {n} run x{steps / (20.0 * n):.0f} faster than real time)"
        )
    output(f"UDP swarm, {args.swarm} vehicles flying at --speedup {args.speedup:g}, "
           f"{args.wall_seconds:g} wall s:")  # fmt: skip
    share, achieved, sent = asyncio.run(bench_swarm(args.swarm, args.speedup, args.wall_seconds))
    output(f"  CPU share: {100.0 * share:.1f} % of one core; achieved speed-up x{achieved:.1f}; "
           f"{sent} messages sent")  # fmt: skip
    return 0
