"""An in-memory swarm: N companion cores, N mock vehicles and a simulated network, no sockets.

:class:`InMemorySwarm` steps :class:`~companion.app.core.CompanionCore` objects, the sans-IO
:class:`sitl_mock.vehicle.Vehicle` cores of one shared world and a seeded network (loss,
duplication, reordering by jitter) in simulated time. The vehicles run on the simulated clock
``sim_s``; the companions' one monotonic clock runs ``speedup`` times slower (``sim_s /
speedup``), as a companion beside a sped-up mock vehicle sees it, so the same configuration
gives the same decisions as the live demo. Training runs in line (zero simulated time).

Faults: :meth:`InMemorySwarm.kill` (a companion goes silent), :meth:`InMemorySwarm.restart`
(a fresh core for that drone, restoring its history and state file) and a vehicle-link
outage (``link_down``: no datagrams either way between a companion and its vehicle for an
interval of simulated time);
:meth:`InMemorySwarm.inject` hands a companion datagrams from another source (a spoofer or
another swarm's vehicle): the vehicle's own datagrams come from :func:`vehicle_source`, and the
companion's go to the vehicle only while its endpoint is locked to that source.
"""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.app.core import TICK_S, CompanionCore, old_history, round_config
from companion.app.vehicle import telemetry_requests
from companion.config import SwarmConfig
from companion.core.skyway import network_or_default
from companion.fl.replay import MemoryReplayStore, ReplayStore, begin_boot
from companion.fl.round import RoundNode
from companion.link.codec import EndpointConfig, MavlinkEndpoint
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget
from companion.store.history import FlightHistory
from companion.store.replay_store import HistoryReplayStore
from companion.store.state import StateFile, state_path
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import Scenario
from sitl_mock.server import Swarm as MockSwarm
from sitl_mock.server import SwarmConfig as MockConfig
from sitl_mock.vehicle import Vehicle

__all__ = ["InMemorySwarm", "NetConfig", "SimPeer", "SimVehicleLink", "vehicle_source"]

EPOCH_UNIX_S = 1.7e9
"""The mock vehicles' Unix epoch (fixed, so runs repeat)."""


class _Same:
    """The default of ``vehicle_sign_key_hex``: the companions' own key."""


_SAME = _Same()


def vehicle_source(drone_id: int) -> tuple[str, int]:
    """The address the in-memory vehicle of ``drone_id`` speaks from (the demo's layout)."""
    return ("127.0.0.1", 14540 + drone_id - 1)


@dataclass(frozen=True, slots=True)
class NetConfig:
    """The simulated peer network's impairments (seeded)."""

    loss: float = 0.0
    dup: float = 0.0
    latency_s: float = 0.002
    jitter_s: float = 0.0
    """Uniform extra delay per datagram (reorders datagrams closer than this)."""
    seed: int = 0


@dataclass
class _Net:
    cfg: NetConfig
    queue: list[tuple[float, int, int, bytes]] = field(default_factory=list)
    rng: random.Random = field(default_factory=random.Random)
    seq: int = 0
    dropped: int = 0
    duplicated: int = 0

    def send(self, dest: int, data: bytes, mono_s: float) -> None:
        if self.rng.random() < self.cfg.loss:
            self.dropped += 1
            return
        copies = 2 if self.rng.random() < self.cfg.dup else 1
        self.duplicated += copies - 1
        for _ in range(copies):
            at = mono_s + self.cfg.latency_s + self.rng.random() * self.cfg.jitter_s
            self.seq += 1
            heapq.heappush(self.queue, (at, self.seq, dest, data))

    def due(self, mono_s: float) -> list[tuple[int, bytes]]:
        out = []
        while self.queue and self.queue[0][0] <= mono_s:
            _, _, dest, data = heapq.heappop(self.queue)
            out.append((dest, data))
        return out


class SimVehicleLink:
    """The core's :class:`~companion.app.core.VehiclePort` over a sans-IO endpoint in memory."""

    def __init__(self, config: EndpointConfig, clock: Callable[[], float]) -> None:
        self.endpoint = MavlinkEndpoint(config)
        self._clock = clock

    def send_command(self, spec: CommandSpec, *, supersede: bool = False) -> int:
        """Queue a command (retried by the endpoint)."""
        return self.endpoint.send_command(spec, self._clock(), supersede=supersede)

    def send_position_target(self, target: PositionTarget) -> None:
        """Queue a SET_POSITION_TARGET_GLOBAL_INT."""
        self.endpoint.send_position_target(target, self._clock())

    def send_statustext(self, text: str, severity: int = 6) -> None:
        """Queue a STATUSTEXT."""
        self.endpoint.send_statustext(text, severity)

    def send_named_value_float(self, name: str, value: float) -> None:
        """Queue a NAMED_VALUE_FLOAT."""
        self.endpoint.send_named_value_float(name, value, self._clock())

    def send_message(self, msg: Any) -> None:
        """Queue a pymavlink message (PARAM_REQUEST_READ, PARAM_SET)."""
        self.endpoint.send_message(msg, self._clock())


class SimPeer:
    """The core's :class:`~companion.app.core.PeerPort` over a :class:`RoundNode` in memory."""

    def __init__(self, node: RoundNode, clock: Callable[[], float]) -> None:
        self.node = node
        self._clock = clock

    def start_round(self) -> int:
        """Leader: start a round now."""
        return self.node.start_round(self._clock())

    def submit_update(
        self, weights: Sequence[npt.ArrayLike], n_samples: int, *, round_no: int | None = None
    ) -> bool:
        """Answer the pending training request."""
        return self.node.submit_update(weights, n_samples, self._clock(), round_no=round_no)

    def broadcast_app(self, payload: bytes, tag: int = 0) -> None:
        """Send an application payload to every peer."""
        self.node.broadcast_app(payload, self._clock(), tag)


@dataclass
class _Drone:
    core: CompanionCore
    link: SimVehicleLink
    peer: SimPeer
    history: FlightHistory | None
    alive: bool = True


class InMemorySwarm:
    """N companions and N mock vehicles stepped in simulated time.

    Parameters
    ----------
    cfg : SwarmConfig
        The companions' configuration (``history_dir`` holds each drone's old history).
    scenario : Scenario
        The mock vehicles' scenario.
    speedup : float
        Vehicle seconds per companion (monotonic) second, as ``sitl-mock --speedup``.
    net : NetConfig
        The peer network's impairments.
    say : callable, optional
        Progress lines, ``(drone_id, line)``.
    use_history : bool
        Open ``history_dir/drone<ID>.sqlite`` (old history in, this flight out).
    autopilot : Autopilot
        Which autopilot the mock vehicles imitate (``sitl-mock --autopilot``).
    vehicle_sign_key_hex : str or None, optional
        The mock vehicles' signing key when it differs from ``cfg.sign_key_hex`` (a signing
        mistake: another key, or ``None`` for none); by default the companions' key.
    """

    def __init__(
        self,
        cfg: SwarmConfig,
        scenario: Scenario,
        *,
        speedup: float = 15.0,
        net: NetConfig | None = None,
        say: Callable[[int, str], None] | None = None,
        use_history: bool = True,
        step_s: float = 0.05,
        autopilot: Autopilot = Autopilot.ARDUPILOT,
        vehicle_sign_key_hex: str | _Same | None = _SAME,
    ) -> None:
        self.cfg = cfg
        self.speedup = speedup
        self.step_s = step_s
        self.sim_s = 0.0
        self._say = say or (lambda d, s: None)
        self.lines: list[str] = []
        """Every companion's progress lines, in order."""
        self.use_history = use_history
        vkey = cfg.sign_key_hex if isinstance(vehicle_sign_key_hex, _Same) else vehicle_sign_key_hex
        sign = bytes.fromhex(vkey) if vkey else None
        mcfg = MockConfig(
            count=len(cfg.drones),
            network=network_or_default(None if cfg.network == "default" else cfg.network),
            scenario=scenario,
            speedup=speedup,
            gcs=None,
            sign_key=sign,
            autopilot=autopilot,
        )
        self.mock = MockSwarm(mcfg, epoch_unix_s=EPOCH_UNIX_S)
        self.vehicles: dict[int, Vehicle] = {v.sysid: v for v in self.mock.vehicles}
        self.net = _Net(net or NetConfig())
        self.net.rng.seed(self.net.cfg.seed)
        self.link_down: dict[int, list[tuple[float, float]]] = {}
        """Per drone the vehicle-link outages, (from, to) in simulated s."""
        self.replay_stores: dict[int, MemoryReplayStore] = {}
        """Per drone its federated replay state when there is no history (kept over restarts)."""
        self.drones: dict[int, _Drone] = {d: self._make(d, 1) for d in cfg.drone_ids}
        n = len(cfg.drone_ids)
        self._next_tick = {d: TICK_S * i / n for i, d in enumerate(cfg.drone_ids)}
        """Per drone its next tick (monotonic s): the ticks are staggered over the period, as
        separate processes' ticks are, so no follower always waits one whole tick for a plan."""

    @property
    def mono_s(self) -> float:
        """The companions' monotonic clock."""
        return self.sim_s / self.speedup

    def _make(self, drone_id: int, counter_start: int) -> _Drone:
        cfg = self.cfg
        core = CompanionCore(cfg, drone_id, say=lambda s: self.say(drone_id, s))
        history = None
        if self.use_history:
            history = FlightHistory.open(
                cfg.history_dir / f"drone{drone_id}.sqlite", drone_id, swarm_id=cfg.swarm_id
            )
            if not history.begin_flight(core.flight_id, EPOCH_UNIX_S + self.sim_s):
                core.say(f"drone {drone_id}: resuming flight {core.flight_id} from history")
            core.history = history
            core.old = old_history(history, core.profile, core.me.payload_kg)
            core.attach_state(
                StateFile(
                    state_path(cfg.history_dir, drone_id),
                    drone_id=drone_id,
                    swarm_id=cfg.swarm_id,
                    flight_id=core.flight_id,
                )
            )
        ecfg = EndpointConfig(
            vehicle_sysid=drone_id,
            sign_key_hex=cfg.sign_key_hex,
            telemetry=telemetry_requests(cfg.telemetry_hz),
        )
        link = SimVehicleLink(ecfg, lambda: self.mono_s)
        weights = [w.astype(np.float32) for w in core.predictor.get_weights()]
        store: ReplayStore = (
            HistoryReplayStore(history)
            if history is not None
            else self.replay_stores.setdefault(drone_id, MemoryReplayStore())
        )
        replay = begin_boot(store.load(), EPOCH_UNIX_S + self.sim_s)
        store.save(replay)
        node = RoundNode(
            round_config(cfg, drone_id, counter_start),
            weights,
            replay=replay,
            on_replay_state=store.save,
        )
        peer = SimPeer(node, lambda: self.mono_s)
        core.link, core.peer = link, peer
        return _Drone(core, link, peer, history)

    def say(self, drone_id: int, line: str) -> None:
        """Keep ``line`` (and pass it on)."""
        self.lines.append(line)
        self._say(drone_id, line)

    def is_leader(self, drone_id: int) -> bool:
        """Whether ``drone_id``'s node is the leader now."""
        return self.drones[drone_id].peer.node.is_leader

    # ------------------------------------------------------------------ faults
    def kill(self, drone_id: int) -> None:
        """The companion of ``drone_id`` goes silent (its vehicle flies on)."""
        self.drones[drone_id].alive = False

    def restart(self, drone_id: int) -> CompanionCore:
        """A fresh companion for ``drone_id`` (resuming from its history)."""
        old = self.drones[drone_id]
        if old.history is not None:
            old.history.close()
        d = self._make(drone_id, int(self.mono_s * 1e6) + 10**9)
        self.drones[drone_id] = d
        return d.core

    def inject(self, drone_id: int, data: bytes, source: tuple[str, int]) -> None:
        """Datagram ``data`` from ``source`` (not the vehicle) reaches the companion of
        ``drone_id`` now; what the companion sends back goes to ``source`` if it is locked to
        it (then the vehicle does not get it)."""
        d = self.drones[drone_id]
        if not d.alive:
            return
        for ev in d.link.endpoint.feed(data, self.mono_s, source=source):
            d.core.on_link(ev)

    def _down(self, drone_id: int) -> bool:
        return any(a <= self.sim_s < b for a, b in self.link_down.get(drone_id, ()))

    # ------------------------------------------------------------------ stepping
    def core(self, drone_id: int) -> CompanionCore:
        """The companion core of ``drone_id``."""
        return self.drones[drone_id].core

    def step(self) -> None:
        """Advance the simulated time by one step and exchange everything due."""
        self.sim_s += self.step_s
        now, mono = self.sim_s, self.mono_s
        for did, d in self.drones.items():
            veh = self.vehicles[did]
            frames = veh.datagrams_to_send(now)
            if not d.alive:
                continue
            ep = d.link.endpoint
            down = self._down(did)
            src = vehicle_source(did)
            events = [] if down else [e for f in frames for e in ep.feed(f, mono, source=src)]
            events += ep.handle_timer(mono)
            for ev in events:
                d.core.on_link(ev)
            for rev in d.peer.node.handle_timer(mono):
                d.core.on_round(rev, mono)
        for dest, data in self.net.due(mono):
            to = self.drones.get(dest)
            if to is None or not to.alive:
                continue
            for rev in to.peer.node.receive(data, mono):
                to.core.on_round(rev, mono)
        for did, d in self.drones.items():
            if not d.alive:
                continue
            if mono >= self._next_tick[did]:
                self._next_tick[did] += TICK_S * max(
                    1, int((mono - self._next_tick[did]) / TICK_S) + 1
                )
                d.core.tick(mono)
            while d.core.train_requests:
                req = d.core.train_requests.pop(0)
                d.core.submit(req, d.core.train(req)())
            d.core.gcs_out.clear()
            for dest, data in d.peer.node.datagrams_to_send(mono):
                self.net.send(dest, data, mono)
            out = d.link.endpoint.datagrams_to_send(mono)
            to_vehicle = d.link.endpoint.destination in (None, vehicle_source(did))
            if not self._down(did) and to_vehicle:
                for data in out:
                    self.vehicles[did].receive(data, now)

    def run(self, until_sim_s: float, stop: Callable[[InMemorySwarm], bool] | None = None) -> None:
        """Step until ``until_sim_s`` or every live companion finished (or ``stop``)."""
        while self.sim_s < until_sim_s:
            self.step()
            if stop is not None and stop(self):
                return
            live = [d for d in self.drones.values() if d.alive]
            if live and all(d.core.finished(self.mono_s) for d in live):
                return

    def close(self) -> None:
        """Close the histories."""
        for d in self.drones.values():
            if d.history is not None:
                d.history.close()
                d.history = None
