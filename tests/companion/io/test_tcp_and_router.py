"""The vehicle link's TCP client reconnect and ``udpout:`` to a mavlink-router-like UDP hub, with
the sans-IO mock vehicle on loopback (127.0.0.1 only, every wait bounded)."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

from companion.core.skyway import default_network
from companion.io.mavlink_udp import MavlinkLink
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, LinkEvent, MessageReceived
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from companion.mavlink.dialect import mavlink2
from companion.mavlink.framing import Framer
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World

SPEEDUP = 4.0


def config() -> EndpointConfig:
    return EndpointConfig(vehicle_sysid=1, lost_after_s=1.0, heartbeat_interval_s=0.2)


async def _wait_for(pred: Any, timeout_s: float = 10.0) -> None:
    async def loop() -> None:
        while not pred():
            await asyncio.sleep(0.01)

    await asyncio.wait_for(loop(), timeout_s)


class SimVehicle:
    """The sans-IO vehicle on the loop clock (x4)."""

    def __init__(self) -> None:
        self.loop = asyncio.get_running_loop()
        self.t0 = self.loop.time()
        self.v = Vehicle(VehicleConfig(sysid=1), World(default_network()), 1.7e9)

    def now_s(self) -> float:
        return (self.loop.time() - self.t0) * SPEEDUP


class TcpVehicle(SimVehicle):
    """ArduPilot SITL's shape: a TCP server (its 5760) streaming to every client."""

    def __init__(self) -> None:
        super().__init__()
        self.writers: list[asyncio.StreamWriter] = []
        self.server: asyncio.Server | None = None
        self.connections = 0

    async def serve(self, port: int = 0) -> int:
        self.server = await asyncio.start_server(self._client, "127.0.0.1", port)
        return int(self.server.sockets[0].getsockname()[1])

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        self.writers.append(writer)
        framer = Framer()
        with contextlib.suppress(ConnectionError, OSError):
            while data := await reader.read(4096):
                frames = framer.feed(data)
                if frames:
                    self.v.receive(b"".join(f.raw for f in frames), self.now_s())

    def pump(self) -> None:
        frames = self.v.datagrams_to_send(self.now_s())
        for w in list(self.writers):
            if w.is_closing():
                self.writers.remove(w)
            elif frames:
                w.write(b"".join(frames))

    async def drop(self) -> None:
        """Close every connection and stop listening (SITL restarted)."""
        assert self.server is not None
        self.server.close()
        for w in self.writers:
            w.close()
        self.writers.clear()
        await self.server.wait_closed()


async def _pumping(veh: Any) -> None:
    while True:
        veh.pump()
        await asyncio.sleep(0.01)


async def test_tcp_client_recovers_when_the_server_comes_back() -> None:
    veh = TcpVehicle()
    port = await veh.serve()
    pump = asyncio.create_task(_pumping(veh))
    events: list[LinkEvent] = []
    link = MavlinkLink(config(), f"tcp:127.0.0.1:{port}", events.append, reconnect_s=0.1)
    try:
        async with link:
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            await veh.drop()
            await _wait_for(lambda: any(isinstance(e, LinkLost) for e in events))
            await asyncio.sleep(0.3)  # refused connections meanwhile
            await veh.serve(port)
            await _wait_for(lambda: any(isinstance(e, LinkRecovered) for e in events))
            rec = next(e for e in events if isinstance(e, LinkRecovered))
            assert rec.gap.duration_s >= 1.0  # the gap is recorded: at least the loss timeout
            assert link.reconnects >= 1 and veh.connections >= 2
            acc = await asyncio.wait_for(link.command(cmds.change_speed(5.0)), 10.0)
            assert acc.spec.command == 178
            assert link.endpoint.stats.bad_frames == 0
    finally:
        pump.cancel()
        if veh.server is not None:
            veh.server.close()


class Hub(asyncio.DatagramProtocol):
    """mavlink-router's UDP server endpoint (MAVProxy ``--out udpin:``) in a few lines: what
    the vehicle sends goes to every address that has sent the hub a datagram, what those send
    goes to the vehicle."""

    def __init__(self) -> None:
        self.transport: asyncio.DatagramTransport | None = None
        self.vehicle: Any = None
        self.clients: list[Any] = []
        self.first_from_client: list[bytes] = []

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        assert self.transport is not None
        if addr == self.vehicle:
            for c in self.clients:
                self.transport.sendto(data, c)
            return
        if addr not in self.clients:
            self.clients.append(addr)
        self.first_from_client.append(data)
        if self.vehicle is not None:
            self.transport.sendto(data, self.vehicle)


class UdpVehicle(SimVehicle, asyncio.DatagramProtocol):
    """The vehicle's side of the router (its UART in real life), on UDP to the hub."""

    def __init__(self, hub: Any) -> None:
        SimVehicle.__init__(self)
        self.hub = hub
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.v.receive(data, self.now_s())

    def pump(self) -> None:
        if self.transport is not None:
            for f in self.v.datagrams_to_send(self.now_s()):
                self.transport.sendto(f, self.hub)


async def test_udpout_to_a_router_hub_speaks_first_and_gets_answers() -> None:
    loop = asyncio.get_running_loop()
    hub_tr, hub = await loop.create_datagram_endpoint(Hub, local_addr=("127.0.0.1", 0))
    hub_addr = hub_tr.get_extra_info("sockname")[:2]
    events: list[LinkEvent] = []
    link = MavlinkLink(config(), f"udpout:127.0.0.1:{hub_addr[1]}", events.append)
    veh_tr: asyncio.DatagramTransport | None = None
    pump: asyncio.Task[None] | None = None
    try:
        async with link:
            # no vehicle behind the hub yet: the companion must speak first, periodically
            await _wait_for(lambda: len(hub.first_from_client) >= 3)
            rx = mavlink2.MAVLink(None)
            heard = [m for d in hub.first_from_client for m in rx.parse_buffer(d) or []]
            hbs = [m for m in heard if m.get_type() == "HEARTBEAT"]
            assert len(hbs) >= 3
            assert all(m.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER for m in hbs)
            assert all(m.get_srcComponent() == 191 for m in hbs)
            assert not any(isinstance(e, LinkEstablished) for e in events)
            veh_tr, veh = await loop.create_datagram_endpoint(
                lambda: UdpVehicle(hub_addr), local_addr=("127.0.0.1", 0)
            )
            hub.vehicle = veh_tr.get_extra_info("sockname")[:2]
            pump = asyncio.create_task(_pumping(veh))
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            acc = await asyncio.wait_for(link.command(cmds.change_speed(6.0)), 10.0)
            assert acc.spec.command == 178
            want = {"GLOBAL_POSITION_INT", "SYS_STATUS", "HEARTBEAT"}
            await _wait_for(
                lambda: want <= {e.type for e in events if isinstance(e, MessageReceived)}
            )
            assert hub.clients == [link.local_address]
    finally:
        if pump is not None:
            pump.cancel()
        if veh_tr is not None:
            veh_tr.close()
        hub_tr.close()
