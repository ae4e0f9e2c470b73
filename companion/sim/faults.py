"""Fault injection on top of :class:`~companion.sim.swarm.InMemorySwarm` (pure, no sockets).

:class:`ChaosSwarm` keeps the in-memory swarm's API and adds what the chaos matrix
(``python -m tools.chaos``) needs: datagrams injected into a companion's peer node or vehicle
link as an attacker would send them, a companion stopped and resumed (``SIGSTOP``/``SIGCONT``),
a vehicle rebooted (:meth:`sitl_mock.vehicle.Vehicle.reboot`) or replaced by a fresh one at its
start node (``sitl-mock`` killed and started again: ``time_boot_ms`` from 0, on the ground,
disarmed), and a companion whose vehicle-link signing key differs from the vehicle's.

The in-memory vehicle link has no addresses: a spoofed vehicle (frames claiming the vehicle's
sysid from another address) is modelled as frames fed into the same link; the address half of
that attack needs the live run.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from companion.app.vehicle import telemetry_requests
from companion.link.codec import EndpointConfig
from companion.sim.swarm import EPOCH_UNIX_S, InMemorySwarm, SimVehicleLink, _Net
from sitl_mock.vehicle import Vehicle

__all__ = ["ChaosSwarm", "TapNet"]

TAP_KEEP = 64
"""How many recent peer datagrams :class:`TapNet` keeps (for replays)."""


@dataclass
class TapNet(_Net):
    """The simulated peer network, keeping the last :data:`TAP_KEEP` datagrams sent."""

    recent: deque[tuple[int, bytes]] = field(default_factory=lambda: deque(maxlen=TAP_KEEP))

    def send(self, dest: int, data: bytes, mono_s: float) -> None:
        """Record ``(dest, data)`` and send it through the impaired network."""
        self.recent.append((dest, data))
        super().send(dest, data, mono_s)


class ChaosSwarm(InMemorySwarm):
    """An :class:`InMemorySwarm` with fault injection (same constructor and API)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.net = TapNet(self.net.cfg)
        self.net.rng.seed(self.net.cfg.seed)
        self.injected_peer = 0
        """Datagrams injected into peer nodes."""
        self.injected_vehicle = 0
        """Datagrams injected into vehicle links."""

    @property
    def tap(self) -> TapNet:
        """The peer network (with its recent datagrams)."""
        assert isinstance(self.net, TapNet)
        return self.net

    # ------------------------------------------------------------------ injection
    def inject_peer(self, drone_id: int, data: bytes) -> None:
        """Deliver ``data`` to ``drone_id``'s peer node now (as from an unknown sender)."""
        d = self.drones[drone_id]
        self.injected_peer += 1
        if not d.alive:
            return
        mono = self.mono_s
        for ev in d.peer.node.receive(data, mono):
            d.core.on_round(ev, mono)

    def inject_vehicle(self, drone_id: int, data: bytes) -> None:
        """Feed ``data`` into ``drone_id``'s vehicle link now (as if from the vehicle's port)."""
        d = self.drones[drone_id]
        self.injected_vehicle += 1
        if not d.alive or self._down(drone_id):
            return
        mono = self.mono_s
        for ev in d.link.endpoint.feed(data, mono):
            d.core.on_link(ev)

    # ------------------------------------------------------------------ companions
    def stop(self, drone_id: int) -> None:
        """``SIGSTOP``: the companion hears and says nothing (its state is kept)."""
        self.drones[drone_id].alive = False

    def resume(self, drone_id: int) -> None:
        """``SIGCONT``: the stopped companion runs on from where it stopped."""
        self.drones[drone_id].alive = True

    def set_link_key(self, drone_id: int, sign_key_hex: str | None) -> None:
        """Give ``drone_id``'s companion a vehicle link signing with ``sign_key_hex`` (``None``:
        unsigned), whatever key the vehicle has."""
        d = self.drones[drone_id]
        ecfg = EndpointConfig(
            vehicle_sysid=drone_id,
            sign_key_hex=sign_key_hex,
            telemetry=telemetry_requests(self.cfg.telemetry_hz),
        )
        d.link = SimVehicleLink(ecfg, lambda: self.mono_s)
        d.core.link = d.link

    # ------------------------------------------------------------------ vehicles
    def reboot_vehicle(self, drone_id: int) -> None:
        """The autopilot restarts now (:meth:`Vehicle.reboot`: a brown-out where it is)."""
        self.vehicles[drone_id].reboot(self.sim_s)

    def fresh_vehicle(self, drone_id: int) -> Vehicle:
        """Replace the vehicle by a new one at its start node (``sitl-mock`` restarted):
        ``time_boot_ms`` from 0, disarmed on the ground, the same configuration."""
        old = self.vehicles[drone_id]
        v = Vehicle(old.config, self.mock.world, EPOCH_UNIX_S, self.sim_s, self.mock.truth)
        self.vehicles[drone_id] = v
        return v

    def vehicle_outage(self, drone_id: int, from_sim_s: float, to_sim_s: float) -> None:
        """No datagrams either way between ``drone_id``'s companion and vehicle in the interval."""
        self.link_down.setdefault(drone_id, []).append((from_sim_s, to_sim_s))
