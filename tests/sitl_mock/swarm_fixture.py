"""Run a mock swarm on loopback inside a test's event loop."""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator
from pathlib import Path

from companion.core.skyway import default_network
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import Scenario
from sitl_mock.server import Swarm, SwarmConfig


def free_udp_ports(n: int) -> int:
    """A base port with ``n`` consecutive free UDP ports on 127.0.0.1 (best effort)."""
    for _ in range(50):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        base = int(s.getsockname()[1])
        s.close()
        if base + n >= 65535:
            continue
        socks = []
        try:
            for i in range(n):
                t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(t)
                t.bind(("127.0.0.1", base + i))
            return base
        except OSError:
            continue
        finally:
            for t in socks:
                t.close()
    raise RuntimeError("no free UDP ports")


@contextlib.asynccontextmanager
async def running_swarm(
    count: int = 1,
    speedup: float = 10.0,
    autopilot: Autopilot = Autopilot.ARDUPILOT,
    record_dir: Path | None = None,
    scenario: Scenario | None = None,
    sign_key: bytes | None = None,
) -> AsyncIterator[Swarm]:
    base = free_udp_ports(count)
    swarm = Swarm(
        SwarmConfig(
            count=count,
            network=default_network(),
            scenario=scenario or Scenario(),
            autopilot=autopilot,
            speedup=speedup,
            base_port=base,
            gcs=None,
            record_dir=record_dir,
            truth_path=record_dir / "ground_truth.json" if record_dir else None,
            sign_key=sign_key,
        )
    )
    await swarm.start()
    task = asyncio.create_task(swarm.run(duration_s=3600.0))
    try:
        yield swarm
    finally:
        swarm.stop()
        await asyncio.wait_for(task, timeout=10.0)
