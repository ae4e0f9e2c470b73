"""The asyncio edges on loopback: vehicle link over UDP/TCP, federated peers over UDP."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import pytest

from companion.fl.round import (
    RoundCompleted,
    RoundConfig,
    RoundEvent,
    RoundNode,
    TrainRequested,
    fedavg,
)
from companion.io.mavlink_udp import MavlinkLink
from companion.io.peer_udp import Impairment, PeerLink
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, LinkEvent, MessageReceived
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from companion.mavlink.connection import EndpointError
from tests.companion.link.helpers import FakeVehicle


def fast() -> EndpointConfig:
    """Heartbeats at 10 Hz, link lost after 0.5 s: the same logic, faster."""
    return EndpointConfig(vehicle_sysid=1, heartbeat_interval_s=0.1, lost_after_s=0.5, telemetry=())


class VehicleUdp(asyncio.DatagramProtocol):
    """A scripted vehicle on 127.0.0.1: heartbeats at 10 Hz, ACKs commands."""

    def __init__(self, result: int = 0) -> None:
        self.veh = FakeVehicle(1)
        self.result = result
        self.transport: asyncio.DatagramTransport | None = None
        self.peer: Any = None
        self.silent = False
        self.received: list[Any] = []

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.peer = addr
        for m in self.veh.decode([data]):
            self.received.append(m)
            if m.get_type() == "COMMAND_LONG" and self.transport is not None:
                self.transport.sendto(self.veh.ack(m.command, self.result), addr)

    async def beat(self) -> None:
        while True:
            if self.peer is not None and not self.silent and self.transport is not None:
                self.transport.sendto(self.veh.heartbeat(), self.peer)
            await asyncio.sleep(0.1)


async def _wait_for(pred: Any, timeout_s: float = 5.0) -> None:
    async def loop() -> None:
        while not pred():
            await asyncio.sleep(0.01)

    await asyncio.wait_for(loop(), timeout_s)


async def test_udp_link_commands_heartbeats_and_link_loss_recovery() -> None:
    loop = asyncio.get_running_loop()
    transport, vehicle = await loop.create_datagram_endpoint(
        VehicleUdp, local_addr=("127.0.0.1", 0)
    )
    port = transport.get_extra_info("sockname")[1]
    events: list[LinkEvent] = []
    link = MavlinkLink(fast(), f"udpout:127.0.0.1:{port}", events.append)
    beat = loop.create_task(vehicle.beat())
    try:
        async with link:
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            acc = await asyncio.wait_for(link.command(cmds.change_speed(6.0)), 5.0)
            assert acc.spec.command == 178
            hbs = [m for m in vehicle.received if m.get_type() == "HEARTBEAT"]
            assert hbs and hbs[0].get_srcComponent() == 191 and hbs[0].type == 18
            vehicle.silent = True
            await _wait_for(lambda: any(isinstance(e, LinkLost) for e in events))
            vehicle.silent = False
            await _wait_for(lambda: any(isinstance(e, LinkRecovered) for e in events))
            rec = next(e for e in events if isinstance(e, LinkRecovered))
            assert rec.gap.duration_s >= 0.5
            link.send_named_value_float("TTF", 42.0)
            await _wait_for(
                lambda: any(m.get_type() == "NAMED_VALUE_FLOAT" for m in vehicle.received)
            )
            assert any(isinstance(e, MessageReceived) for e in events)
    finally:
        beat.cancel()
        transport.close()


async def test_udp_command_denied_raises() -> None:
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(
        lambda: VehicleUdp(result=2), local_addr=("127.0.0.1", 0)
    )
    port = transport.get_extra_info("sockname")[1]
    link = MavlinkLink(fast(), f"udpout:127.0.0.1:{port}", lambda e: None)
    try:
        async with link:
            with pytest.raises(cmds.CommandFailedError, match="DENIED"):
                await asyncio.wait_for(link.command(cmds.takeoff(10.0)), 5.0)
    finally:
        transport.close()


async def test_udpin_answers_the_sender_and_tcpin_is_refused() -> None:
    events: list[LinkEvent] = []
    link = MavlinkLink(fast(), "udpin:127.0.0.1:0", events.append)
    loop = asyncio.get_running_loop()
    async with link:
        assert link.local_address is not None
        transport, vehicle = await loop.create_datagram_endpoint(
            VehicleUdp, remote_addr=link.local_address
        )
        try:
            vehicle.transport = transport
            transport.sendto(vehicle.veh.heartbeat())
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            await _wait_for(lambda: any(m.get_type() == "HEARTBEAT" for m in vehicle.received))
        finally:
            transport.close()
    with pytest.raises(EndpointError, match="tcpin"):
        MavlinkLink(EndpointConfig(), "tcpin:127.0.0.1:0", lambda e: None)


async def test_tcp_link_reconnects_after_the_server_drops_it() -> None:
    veh = FakeVehicle(1)
    conns: list[asyncio.StreamWriter] = []

    # each frame is sent in two pieces to exercise stream reassembly
    async def serve_split(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        conns.append(writer)
        try:
            while not writer.is_closing():
                frame = veh.heartbeat()
                writer.write(frame[:7])
                await writer.drain()
                await asyncio.sleep(0.01)
                writer.write(frame[7:])
                await writer.drain()
                await asyncio.sleep(0.04)
        except (ConnectionError, OSError):
            pass

    server = await asyncio.start_server(serve_split, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    events: list[LinkEvent] = []
    link = MavlinkLink(
        fast(),
        f"tcp:127.0.0.1:{port}",
        events.append,
        reconnect_s=0.1,
    )
    try:
        async with link:
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            conns[0].close()  # the vehicle drops the connection
            await _wait_for(lambda: len(conns) >= 2)
            n = len(events)
            await _wait_for(lambda: sum(isinstance(e, MessageReceived) for e in events[n:]) >= 3)
            assert link.reconnects >= 1
            assert link.endpoint.stats.bad_frames == 0
    finally:
        server.close()
        await server.wait_closed()


@pytest.mark.parametrize("loss", [0.0, 0.3])
async def test_three_peers_run_a_round_over_loopback_udp(loss: float) -> None:
    n = 3
    key = b"k" * 32
    shapes = [(30, 20), (20,)]  # 2.5 KB: chunked
    results: list[RoundCompleted] = []
    submitted: dict[int, tuple[list[np.ndarray], int]] = {}
    links: dict[int, PeerLink] = {}
    loop = asyncio.get_running_loop()

    def handler(node_id: int) -> Any:
        def on_event(ev: RoundEvent) -> None:
            if isinstance(ev, TrainRequested):
                rng = np.random.default_rng(node_id)
                w = [(b + rng.normal(size=b.shape)).astype(np.float32) for b in ev.weights]
                submitted[node_id] = (w, 10 * node_id)
                loop.call_soon(links[node_id].submit_update, w, 10 * node_id)
            elif isinstance(ev, RoundCompleted):
                results.append(ev)

        return on_event

    for i in range(1, n + 1):
        cfg = RoundConfig(
            node_id=i,
            peers=tuple(range(1, n + 1)),
            swarm_id=9,
            key=key,
            heartbeat_interval_s=0.05,
            leader_timeout_s=2.0,  # generous: a loaded CI machine must not look like a crash
            peer_timeout_s=2.0,
            join_wait_s=0.3,
            round_deadline_s=3.0,
            resend_interval_s=0.2,
        )
        node = RoundNode(cfg, [np.zeros(s, np.float32) for s in shapes])
        impair = Impairment(loss=loss, dup=0.1 if loss else 0.0, seed=i)
        links[i] = PeerLink(node, ("127.0.0.1", 0), {}, handler(i), impair=impair)
    for link in links.values():
        await link.start()
    try:
        for i, link in links.items():
            for j, other in links.items():
                if i != j:
                    assert other.local_address is not None
                    link.set_peer_address(j, other.local_address)
        await _wait_for(lambda: all(lk.node.leader == 1 for lk in links.values()))
        links[1].start_round()
        await _wait_for(lambda: bool(results), 12.0)
        r = results[0].result
        assert r.participants == (1, 2, 3)
        want = fedavg([submitted[i] for i in r.participants])
        for a, b in zip(r.weights, want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6)
        await _wait_for(lambda: all(lk.node.model_round == 1 for lk in links.values()), 12.0)
        if loss:
            assert sum(lk.impaired_dropped for lk in links.values()) > 0
    finally:
        for link in links.values():
            await link.close()


def _mavutil_vehicle(port: int, key: bytes | None, out: dict[str, Any]) -> None:
    """A real pymavlink client (mavutil) playing the vehicle: heartbeat, then ACK a command."""
    import time

    from pymavlink import mavutil

    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    try:
        if key is not None:
            m.setup_signing(key, sign_outgoing=True)
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline:
            m.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_QUADROTOR,
                mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                0,
                0,
                mavutil.mavlink.MAV_STATE_ACTIVE,
            )
            msg = m.recv_match(type=["HEARTBEAT", "COMMAND_LONG"], blocking=True, timeout=0.2)
            if msg is None:
                continue
            if msg.get_type() == "HEARTBEAT":
                out["hb_comp"] = msg.get_srcComponent()
                out["hb_type"] = msg.type
            else:
                out["command"] = (msg.command, msg.param1, msg.param2)
                m.mav.command_ack_send(msg.command, 0, 0, 0, msg.get_srcSystem(), 191)
                out["signed_ok"] = key is None or m.mav.signing.goodsig_count > 0
            if "command" in out and "hb_comp" in out:
                return
    finally:
        m.close()


@pytest.mark.parametrize("signed", [False, True])
async def test_mavutil_vehicle_talks_to_the_link(signed: bool) -> None:
    key = bytes(range(32, 64))
    events: list[LinkEvent] = []
    cfg = EndpointConfig(vehicle_sysid=0, telemetry=(), sign_key_hex=key.hex() if signed else None)
    link = MavlinkLink(cfg, "udpin:127.0.0.1:0", events.append)
    out: dict[str, Any] = {}
    async with link:
        assert link.local_address is not None
        worker = asyncio.create_task(
            asyncio.to_thread(_mavutil_vehicle, link.local_address[1], key if signed else None, out)
        )
        await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events), 8.0)
        acc = await asyncio.wait_for(link.command(cmds.change_speed(7.5)), 8.0)
        await asyncio.wait_for(worker, 10.0)
    assert acc.spec.command == 178
    assert out["command"] == (178, 1.0, 7.5)
    assert out["hb_comp"] == 191 and out["hb_type"] == 18
    assert out["signed_ok"]
    assert link.endpoint.sysid == 1
