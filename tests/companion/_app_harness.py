"""A live swarm on loopback for the companion app tests: the real ``sitl-mock`` CLI as a
subprocess (sped up, recording ground truth) and N in-process :class:`Companion` objects
(udpout to the vehicles' own sockets, peers on OS-chosen ports), everything bounded."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.app.runtime import Companion
from companion.config import SwarmConfig, loads_config

REPO = Path(__file__).resolve().parents[2]


def swarm_toml(
    n: int,
    payloads: tuple[float, ...],
    destination: int,
    window: tuple[float, float],
    *,
    composer: str = "heuristic",
    predictor: str = "oracle",
    scenario: Path | None = None,
    history_dir: Path,
    cruise_alt_m: float = 10.0,
    sign_key: str | None = None,
) -> str:
    """A swarm configuration (placeholder addresses; the harness overrides them)."""
    lines = [
        "[swarm]",
        "id = 99",
        'key = "000102030405060708090a0b0c0d0e0f"',
        f'composer = "{composer}"',
        f'predictor = "{predictor}"',
        f"cruise_alt_m = {cruise_alt_m}",
        f'history_dir = "{history_dir}"',
        "telemetry_hz = 1",
    ]
    if scenario is not None:
        lines.append(f'scenario = "{scenario}"')
    if sign_key is not None:
        lines.append(f'sign_key = "{sign_key}"')
    lines += [
        "[request]",
        "source = 0",
        f"destination = {destination}",
        f"window_start_s = {window[0]}",
        f"window_end_s = {window[1]}",
    ]
    for i in range(1, n + 1):
        lines += [
            "[[drone]]",
            f"id = {i}",
            f"payload_kg = {payloads[i - 1]}",
            f'vehicle = "udpout:127.0.0.1:{20000 + i}"',
            f'peer = "127.0.0.1:{21000 + i}"',
        ]
    return "\n".join(lines) + "\n"


@dataclass
class LiveRun:
    """What a live run produced."""

    cfg: SwarmConfig
    companions: dict[int, Companion]
    codes: dict[int, int]
    truth: dict[str, Any]
    mock_log: str
    lines: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def plan(self) -> dict[str, Any]:
        """The most advanced plan any companion held."""
        reps = [c.report() for c in self.companions.values()]
        return max((r["plan"] for r in reps), key=lambda p: (len(p["legs"]), p["done"]))


class Harness:
    """Start the mock, the companions, run them to completion (bounded)."""

    def __init__(
        self, tmp: Path, n: int, scenario: Path, speedup: float, sign_key: str | None = None
    ) -> None:
        self.sign_key = sign_key
        self.tmp = tmp
        self.n = n
        self.scenario = scenario
        self.speedup = speedup
        self.mock: subprocess.Popen[str] | None = None
        self.ports: dict[int, int] = {}
        self.lines: list[str] = []

    def start_mock(self) -> None:
        """Start ``sitl-mock`` and read its vehicles' socket ports."""
        argv = [sys.executable, "-m", "sitl_mock.cli", "--swarm", str(self.n), "--scenario",
                str(self.scenario), "--speedup", str(self.speedup), "--base-port", "9",
                "--gcs", "none", "--record", str(self.tmp / "tlogs"), "--status-every", "0",
                "--duration", "5000"]  # fmt: skip
        if self.sign_key is not None:
            argv += ["--sign-key", self.sign_key]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.mock = subprocess.Popen(
            argv, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env,
            cwd=str(REPO),
        )  # fmt: skip
        assert self.mock.stderr is not None
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            line = self.mock.stderr.readline()
            if not line:
                break
            m = re.findall(r"#(\d+):(\d+)", line)
            if "sockets" in line and m:
                self.ports = {int(a): int(b) for a, b in m}
                return
        self.stop_mock()
        raise RuntimeError("sitl-mock did not start")

    def stop_mock(self) -> str:
        """Stop the mock (SIGINT: it writes the ground truth); returns its remaining stderr."""
        p = self.mock
        if p is None:
            return ""
        if p.poll() is None:
            p.send_signal(2)
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        rest = p.stderr.read() if p.stderr is not None else ""
        return rest or ""

    def companion(self, cfg: SwarmConfig, drone: int) -> Companion:
        """A companion for ``drone`` wired to the mock's vehicle socket."""
        return Companion(
            cfg,
            drone,
            run_dir=self.tmp / "reports",
            say=self.lines.append,
            vehicle_override=f"udpout:127.0.0.1:{self.ports[drone]}",
            peer_bind_override=("127.0.0.1", 0),
        )

    async def wire_peers(self, comps: dict[int, Companion]) -> None:
        """Start every companion and tell each where the others listen."""
        for c in comps.values():
            if c.link is None:
                await c.start()
        self.connect(comps)

    @staticmethod
    def connect(comps: dict[int, Companion]) -> None:
        """(Re)tell each companion where the others listen."""
        addrs = {d: c.peer.local_address for d, c in comps.items() if c.peer is not None}
        for d, c in comps.items():
            assert c.peer is not None
            for other, addr in addrs.items():
                if other != d and addr is not None:
                    c.peer.set_peer_address(other, addr)


async def run_live(
    tmp: Path,
    cfg_text: str,
    scenario: Path,
    *,
    speedup: float,
    timeout_s: float = 60.0,
    during: Callable[[Harness, dict[int, Companion], dict[int, asyncio.Task[int]]], Awaitable[None]]
    | None = None,
) -> LiveRun:
    """Run a whole delivery live; ``during`` may kill/restart companions meanwhile."""
    cfg = loads_config(cfg_text, "test.toml", tmp)
    h = Harness(tmp, len(cfg.drones), scenario, speedup, cfg.sign_key_hex)
    t0 = time.monotonic()
    h.start_mock()
    comps: dict[int, Companion] = {}
    tasks: dict[int, asyncio.Task[int]] = {}
    mock_log = ""
    try:
        comps = {d: h.companion(cfg, d) for d in cfg.drone_ids}
        await h.wire_peers(comps)
        tasks = {d: asyncio.create_task(c.run(timeout_s)) for d, c in comps.items()}
        if during is not None:
            await during(h, comps, tasks)
        _done, pending = await asyncio.wait(tasks.values(), timeout=timeout_s + 10.0)
        for t in pending:
            t.cancel()
    finally:
        for t in tasks.values():
            if not t.done():
                t.cancel()
                with contextlib.suppress(BaseException):
                    await t
        mock_log = h.stop_mock()
    codes = {d: (t.result() if t.done() and not t.cancelled() and t.exception() is None else -1)
             for d, t in tasks.items()}  # fmt: skip
    truth: dict[str, Any] = {}
    tp = tmp / "tlogs" / "ground_truth.json"
    if tp.is_file():
        truth = json.loads(tp.read_text())
    return LiveRun(cfg, comps, codes, truth, mock_log, h.lines, time.monotonic() - t0)
