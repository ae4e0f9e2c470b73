"""The per-drone companion's asyncio edge: sockets, clocks, threads and the report file.

One :class:`Companion` per drone wires the edges to its sans-IO
:class:`~companion.app.core.CompanionCore`, which takes every decision:

* the vehicle link (:class:`companion.io.mavlink_udp.MavlinkLink`, component 191): its events
  go to :meth:`CompanionCore.on_link`; the core sends commands through it;
* the federated peers (:class:`companion.io.peer_udp.PeerLink` over
  :class:`companion.fl.round.RoundNode`): events go to :meth:`CompanionCore.on_round`; a
  training request runs in a worker thread and its model goes back to the core;
* the ground station (UDP): the frames the core leaves in ``gcs_out``;
* the durable history (:class:`companion.store.history.FlightHistory`), opened here and
  written by the core, and the state file beside it (:class:`companion.store.state.StateFile`,
  :mod:`companion.app.persist`: what the report needs across a restart);
* a 10 Hz tick with the one monotonic clock (``loop.time()``).

Clocks read here, and only here: ``loop.time()`` (the core's clock), the Unix time a flight
begins (the history) and the round counter's start (replay protection across restarts), and
``perf_counter`` around telemetry for the feature-latency figure.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from companion.app.core import TICK_S, CompanionCore, old_history, round_config
from companion.app.start_errors import bind_error, drone_key, path_error
from companion.app.vehicle import telemetry_requests
from companion.config import SwarmConfig
from companion.fl.replay import begin_boot
from companion.fl.round import RoundEvent, RoundNode, TrainRequested
from companion.io.mavlink_udp import MavlinkLink
from companion.io.peer_udp import PeerLink
from companion.link.codec import EndpointConfig, LinkEvent
from companion.mavlink.connection import parse_endpoint
from companion.store.history import FlightHistory
from companion.store.replay_store import HistoryReplayStore
from companion.store.state import StateFile, state_path

__all__ = ["Companion"]

log = logging.getLogger("companion")


class _GcsProto(asyncio.DatagramProtocol):
    def error_received(self, exc: Exception) -> None:
        pass


class Companion:
    """One drone's companion: the core and its asyncio edges.

    Parameters
    ----------
    cfg : SwarmConfig
        The swarm configuration.
    drone_id : int
        Which drone this is.
    composer : str, optional
        Overrides ``cfg.composer``.
    run_dir : Path, optional
        Where ``companion<ID>.json`` (this companion's report) is written at exit.
    say : callable
        Progress lines (stderr by default).
    """

    def __init__(
        self,
        cfg: SwarmConfig,
        drone_id: int,
        *,
        composer: str | None = None,
        run_dir: Path | None = None,
        say: Callable[[str], None] | None = None,
        vehicle_override: str | None = None,
        peer_bind_override: tuple[str, int] | None = None,
    ) -> None:
        self.cfg = cfg
        self.drone_id = drone_id
        self.core = CompanionCore(cfg, drone_id, composer=composer, say=say)
        self.say = self.core.say
        self.run_dir = run_dir
        self.vehicle_override = vehicle_override
        self.peer_bind_override = peer_bind_override
        self.link: MavlinkLink | None = None
        self.peer: PeerLink | None = None
        self.history: FlightHistory | None = None
        self.exit_code = 1
        self._gcs: asyncio.DatagramTransport | None = None
        self._stop = asyncio.Event()
        self._tasks: set[asyncio.Task[None]] = set()

    # ================================================================== lifecycle
    def stop(self) -> None:
        """Ask the companion to stop (signal handler)."""
        self._stop.set()

    async def start(self) -> None:
        """Open the history, the vehicle link, the peer socket and the GCS socket."""
        cfg, core = self.cfg, self.core
        torch.set_num_threads(1)
        try:
            self.history = FlightHistory.open(
                cfg.history_dir / f"drone{self.drone_id}.sqlite",
                self.drone_id,
                swarm_id=cfg.swarm_id,
            )
        except OSError as exc:
            raise path_error("swarm.history_dir", exc) from None
        resumed = not self.history.begin_flight(core.flight_id, time.time())
        core.history = self.history
        core.old = old_history(self.history, core.profile, core.me.payload_kg)
        if core.old.n:
            self.say(f"drone {self.drone_id}: {core.old.n} feature vectors of old history")
        if resumed:
            self.say(f"drone {self.drone_id}: resuming flight {core.flight_id} from history")
        core.attach_state(
            StateFile(
                state_path(cfg.history_dir, self.drone_id),
                drone_id=self.drone_id,
                swarm_id=cfg.swarm_id,
                flight_id=core.flight_id,
            )
        )
        ecfg = EndpointConfig(
            vehicle_sysid=self.drone_id,
            sign_key_hex=cfg.sign_key_hex,
            telemetry=telemetry_requests(cfg.telemetry_hz),
        )
        self.link = MavlinkLink(ecfg, self.vehicle_override or core.me.vehicle, self._on_link)
        try:
            await self.link.start()
        except OSError as exc:
            key = "--vehicle" if self.vehicle_override else drone_key(cfg, self.drone_id, "vehicle")
            raise bind_error(key, str(self.vehicle_override or core.me.vehicle), exc) from None
        core.link = self.link
        rcfg = round_config(cfg, self.drone_id, time.time_ns() // 1000)
        replay_store = HistoryReplayStore(self.history)
        replay = begin_boot(replay_store.load(), time.time())
        replay_store.save(replay)  # this boot's epoch is durable before its first datagram
        node = RoundNode(
            rcfg,
            [w.astype(np.float32) for w in core.predictor.get_weights()],
            replay=replay,
            on_replay_state=replay_store.save,
        )
        peers = {d.drone_id: d.peer for d in cfg.drones if d.drone_id != self.drone_id}
        bind = self.peer_bind_override or core.me.peer
        self.peer = PeerLink(node, bind, peers, self._on_round)
        try:
            await self.peer.start()
        except OSError as exc:
            key = drone_key(cfg, self.drone_id, "peer")
            raise bind_error(key, f"{bind[0]}:{bind[1]}", exc) from None
        core.peer = self.peer
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, core.warm_up)
        if cfg.gcs is not None:
            ep = parse_endpoint(cfg.gcs)
            tr, _ = await loop.create_datagram_endpoint(_GcsProto, remote_addr=(ep.host, ep.port))
            self._gcs = tr
        self.say(
            f"drone {self.drone_id}: companion up (vehicle {self.link.where}, peers on "
            f"{self.peer.local_address}, composer {core.composer_name}, predictor "
            f"{cfg.predictor})"
        )

    async def close(self) -> None:
        """Close everything (idempotent)."""
        if self.peer is not None:
            await self.peer.close()
        if self.link is not None:
            await self.link.close()
        if self._gcs is not None:
            self._gcs.close()
            self._gcs = None
        if self.history is not None:
            with contextlib.suppress(Exception):
                self.history.close()
            self.history = None
            self.core.history = None

    async def run(self, timeout_s: float | None = None) -> int:
        """Run until the mission is done (and this drone landed) or ``timeout_s`` / stop
        (calls :meth:`start` unless it was called already)."""
        if self.link is None:
            await self.start()
        loop = asyncio.get_running_loop()
        deadline = None if timeout_s is None else loop.time() + timeout_s
        try:
            while not self._stop.is_set():
                self.core.tick(loop.time())
                self._flush_gcs()
                if self.core.finished(loop.time()):
                    stopped = self.core.stopped
                    self.exit_code = 0 if stopped is None else 4
                    if stopped is not None:
                        self.say(f"drone {self.drone_id}: error: {stopped}")
                    break
                if deadline is not None and loop.time() > deadline:
                    self.say(f"drone {self.drone_id}: timeout after {timeout_s:g} s of wall time")
                    self.exit_code = 3
                    break
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._stop.wait(), TICK_S)
            if self._stop.is_set() and self.core.done_mono is None:
                self.exit_code = 130
        finally:
            self.write_report()
            await self.close()
        return self.exit_code

    # ================================================================== edges -> core
    def _on_link(self, ev: LinkEvent) -> None:
        before = self.core.counters.features
        t0 = time.perf_counter()
        self.core.on_link(ev)
        if self.core.counters.features != before:
            self.core.counters.feature_latency_s.append(time.perf_counter() - t0)
        self._flush_gcs()

    def _on_round(self, ev: RoundEvent) -> None:
        loop = asyncio.get_running_loop()
        self.core.on_round(ev, loop.time())
        while self.core.train_requests:
            req = self.core.train_requests.pop(0)
            task = loop.create_task(self._train_and_submit(req))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
        self._flush_gcs()

    async def _train_and_submit(self, ev: TrainRequested) -> None:
        """Train in a worker thread (the links keep running), then answer the round."""
        try:
            model = await asyncio.get_running_loop().run_in_executor(None, self.core.train(ev))
        except Exception:
            log.exception("drone %d: local training failed", self.drone_id)
            return
        self.core.submit(ev, model)

    def _flush_gcs(self) -> None:
        out, self.core.gcs_out = self.core.gcs_out, []
        if self._gcs is None:
            return
        for data in out:
            with contextlib.suppress(OSError):
                self._gcs.sendto(data)

    # ================================================================== report
    def report(self) -> dict[str, Any]:
        """This companion's part of the delivery report."""
        rep = self.core.report()
        ru = resource.getrusage(resource.RUSAGE_SELF)
        rep["cpu_s"] = ru.ru_utime + ru.ru_stime
        rep["max_rss_mb"] = ru.ru_maxrss / 1024.0
        if self.link is not None:
            rep["link"]["reconnects"] = self.link.reconnects
        return rep

    def write_report(self) -> None:
        """Write ``companion<ID>.json`` into the run folder (if any)."""
        if self.run_dir is None:
            return
        self.run_dir.mkdir(parents=True, exist_ok=True)
        path = self.run_dir / f"companion{self.drone_id}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.report(), indent=1, default=str))
        tmp.replace(path)
