"""The asyncio edge: one UDP socket per vehicle, one shared world, a simulated clock.

Vehicle ``i`` (system id ``i``) binds its own UDP socket and sends its telemetry to its companion
at ``companion_host:base_port + i - 1`` (PX4's multi-vehicle convention), to the ground station
address if any, and to every address that has sent it a datagram; answers (COMMAND_ACK,
requested messages, PARAM_VALUE replies, the mission protocol) go only to the address the
request came from, as a real autopilot answers on the receiving channel (:mod:`sitl_mock.routing`).
The simulated clock runs ``speedup`` times faster than wall time; all telemetry
timestamps are simulated.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, cast

from companion.core.energy import PROFILES
from companion.core.skyway import SkywayNetwork, offset_deg
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import GroundTruth, Scenario
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World

log = logging.getLogger(__name__)

MAX_PEERS = 8
"""Addresses learned from incoming datagrams, per vehicle (oldest forgotten first)."""


class SimClock:
    """Simulated seconds since start, running ``speedup`` times faster than ``wall``."""

    def __init__(self, speedup: float, wall: Callable[[], float] = time.monotonic) -> None:
        if not (speedup > 0.0 and math.isfinite(speedup)):
            raise ValueError(f"speed-up must be a positive number, got {speedup!r}")
        self.speedup = speedup
        self._wall = wall
        self._wall0 = wall()

    def now(self) -> float:
        """Simulated time now."""
        return (self._wall() - self._wall0) * self.speedup

    def wall_delay(self, sim_s: float) -> float:
        """Wall seconds until simulated time ``sim_s``."""
        return max(0.0, (sim_s - self.now()) / self.speedup)


@dataclass(frozen=True)
class SwarmConfig:
    """Everything needed to start a swarm."""

    count: int
    network: SkywayNetwork
    scenario: Scenario
    autopilot: Autopilot = Autopilot.ARDUPILOT
    speedup: float = 1.0
    base_port: int = 14540
    companion_host: str = "127.0.0.1"
    bind_host: str = "127.0.0.1"
    gcs: tuple[str, int] | None = ("127.0.0.1", 14550)
    sign_key: bytes | None = None
    record_dir: Path | None = None
    truth_path: Path | None = None
    spacing_m: float = 3.0
    """Drones starting at the same node are spread on a ring of this radius."""
    strict: bool = True
    """Vehicles as strict as the real stack (:attr:`VehicleConfig.strict`)."""
    prearm_s: float = 10.0
    """Simulated seconds of pre-arm period after boot (:attr:`VehicleConfig.prearm_s`)."""
    reposition_supported: bool = True
    """False: DO_REPOSITION is UNSUPPORTED, as on ArduCopter 4.0 and older."""


class TlogWriter:
    """A standard tlog: each frame preceded by its 8-byte big-endian µs timestamp."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fh: IO[bytes] | None = path.open("wb")

    def write(self, unix_us: int, frame: bytes) -> None:
        """Append one frame."""
        if self._fh is not None:
            self._fh.write(struct.pack(">Q", unix_us) + frame)

    def close(self) -> None:
        """Flush and close."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class VehicleEndpoint(asyncio.DatagramProtocol):
    """The UDP edge of one vehicle."""

    def __init__(
        self,
        vehicle: Vehicle,
        clock: SimClock,
        destinations: Sequence[tuple[str, int]],
        tlog: TlogWriter | None,
    ) -> None:
        self.vehicle = vehicle
        self.clock = clock
        self.fixed = list(destinations)
        self.peers: list[tuple[str, int]] = []
        self.tlog = tlog
        self.transport: asyncio.DatagramTransport | None = None
        self.send_errors = 0
        self.internal_errors = 0

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        peer = (str(addr[0]), int(addr[1]))
        now = self.clock.now()
        try:
            accepted = self.vehicle.receive(data, now, src=peer)
        except Exception:  # a bug must not take the swarm down: log, count, carry on
            self.internal_errors += 1
            log.exception("vehicle %d: error handling a datagram", self.vehicle.sysid)
            return
        if accepted and peer not in self.peers and peer not in self.fixed:
            self.peers.append(peer)
            if len(self.peers) > MAX_PEERS:
                self.peers.pop(0)
        if accepted and self.tlog is not None:
            self.tlog.write(self._unix_us(now), data)
        self.flush(now)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable from a destination nobody listens on: normal, count it.
        self.send_errors += 1

    def _unix_us(self, now: float) -> int:
        return round((self.vehicle.epoch_unix_s + now) * 1e6)

    @property
    def local_port(self) -> int:
        """Port the vehicle's socket is bound to."""
        assert self.transport is not None
        port: int = self.transport.get_extra_info("sockname")[1]
        return port

    def flush(self, now: float) -> int:
        """Advance the vehicle to ``now`` and send its frames; returns the number sent."""
        try:
            frames = self.vehicle.addressed_to_send(now)
        except Exception:
            self.internal_errors += 1
            if self.internal_errors <= 5:
                log.exception("vehicle %d: error stepping", self.vehicle.sysid)
            return 0
        if not frames or self.transport is None or self.transport.is_closing():
            return 0
        dests = self.fixed + self.peers
        us = self._unix_us(now)
        for f in frames:
            for d in dests if f.to is None else (cast(tuple[str, int], f.to),):
                self.transport.sendto(f.data, d)
            if self.tlog is not None:
                self.tlog.write(us, f.data)
        return len(frames)


class Swarm:
    """N vehicles, one world, one clock; :meth:`run` drives them until stopped."""

    def __init__(self, config: SwarmConfig, epoch_unix_s: float | None = None) -> None:
        self.config = config
        scenario = config.scenario
        scenario.check_nodes({n.node_id for n in config.network.nodes})
        self.clock = SimClock(config.speedup)
        self.epoch_unix_s = time.time() if epoch_unix_s is None else epoch_unix_s
        self.world = World(config.network)
        profile = PROFILES[scenario.profile]
        self.truth = GroundTruth(scenario, profile.name)
        self.vehicles: list[Vehicle] = []
        by_node: dict[int, int] = {}
        for sysid in range(1, config.count + 1):
            node_id = scenario.start_node_of(sysid)
            node = config.network.node(node_id)
            k = by_node.get(node_id, 0)
            by_node[node_id] = k + 1
            ang = 2.0 * math.pi * k / 8.0
            r = config.spacing_m * (1 + k // 8) if k else 0.0
            lat, lon = offset_deg(node.lat_deg, node.lon_deg, r * math.cos(ang), r * math.sin(ang))
            cfg = VehicleConfig(
                sysid=sysid,
                autopilot=config.autopilot,
                profile=profile,
                home_lat_deg=lat,
                home_lon_deg=lon,
                start_node=node_id,
                spec=scenario.drone(sysid),
                wind=scenario.wind,
                seed=scenario.seed,
                sign_key=config.sign_key,
                protocol_timeout_s=1.5 * config.speedup,
                strict=config.strict,
                prearm_s=config.prearm_s,
                reposition_supported=config.reposition_supported,
            )
            self.vehicles.append(Vehicle(cfg, self.world, self.epoch_unix_s, 0.0, self.truth))
        self.endpoints: list[VehicleEndpoint] = []
        self._stop = asyncio.Event()
        self._last_truth = 0.0

    def stop(self) -> None:
        """Ask :meth:`run` to finish."""
        self._stop.set()

    async def start(self) -> None:
        """Bind one socket per vehicle."""
        loop = asyncio.get_running_loop()
        cfg = self.config
        if cfg.record_dir is not None:
            cfg.record_dir.mkdir(parents=True, exist_ok=True)
        for v in self.vehicles:
            dests = [(cfg.companion_host, cfg.base_port + v.sysid - 1)]
            if cfg.gcs is not None:
                dests.append(cfg.gcs)
            tlog = None
            if cfg.record_dir is not None:
                tlog = TlogWriter(cfg.record_dir / f"vehicle_{v.sysid}.tlog")
            ep = VehicleEndpoint(v, self.clock, dests, tlog)

            def factory(ep: VehicleEndpoint = ep) -> VehicleEndpoint:
                return ep

            await loop.create_datagram_endpoint(factory, local_addr=(cfg.bind_host, 0))
            self.endpoints.append(ep)
            log.debug(
                "vehicle %d (%s) on udp %s:%d -> %s",
                v.sysid,
                cfg.autopilot.value,
                cfg.bind_host,
                ep.local_port,
                ", ".join(f"{h}:{p}" for h, p in dests),
            )

    async def run(
        self,
        duration_s: float | None = None,
        status: Callable[[Swarm], None] | None = None,
        status_every_s: float = 5.0,
    ) -> None:
        """Drive the swarm until :meth:`stop` or ``duration_s`` simulated seconds."""
        if not self.endpoints:
            await self.start()
        next_status = time.monotonic() + status_every_s
        try:
            while not self._stop.is_set():
                now = self.clock.now()
                if duration_s is not None and now >= duration_s:
                    for ep in self.endpoints:
                        ep.flush(duration_s)  # end exactly at the bound
                    break
                for ep in self.endpoints:
                    ep.flush(now)
                wall = time.monotonic()
                if self.truth.changed and wall - self._last_truth > 1.0:
                    self.write_truth()
                if status is not None and wall >= next_status:
                    next_status = wall + status_every_s
                    status(self)
                timers = [t for t in (v.get_timer() for v in self.vehicles) if t is not None]
                nxt = min(timers) if timers else now + 0.1
                delay = min(max(self.clock.wall_delay(nxt), 0.002), 0.05)
                await asyncio.sleep(delay)
        finally:
            self.close()

    def write_truth(self) -> None:
        """Write the ground truth JSON (atomically) if a path is configured."""
        path = self.config.truth_path
        self._last_truth = time.monotonic()
        self.truth.changed = False
        if path is None:
            return
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(self.truth.dumps(), encoding="utf-8")
        os.replace(tmp, path)

    def close(self) -> None:
        """Close sockets and tlogs; write the final ground truth."""
        for ep in self.endpoints:
            if ep.transport is not None:
                ep.transport.close()
            if ep.tlog is not None:
                ep.tlog.close()
        self.write_truth()

    def status_line(self) -> str:
        """One line: simulated time and each vehicle's mode, altitude and battery."""
        parts = [f"t={self.clock.now():7.1f}s"]
        for v in self.vehicles:
            s = v.state()
            parts.append(f"#{s.sysid} {s.mode} {s.rel_alt_m:.0f}m {s.battery_pct:.0f}%")
        return " | ".join(parts)
