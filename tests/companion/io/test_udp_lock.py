"""The ``udpin`` edge on loopback: a second sender of the vehicle's system id is dropped and
counted, and nothing we send reaches it; commands go to the locked vehicle only."""

from __future__ import annotations

import asyncio
import socket
from typing import Any

from companion.io.mavlink_udp import MavlinkLink
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, LinkEvent
from companion.link.health import LinkEstablished
from companion.link.notices import VehicleSpoofed
from tests.companion.link.helpers import FakeVehicle


def _sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def _drain(s: socket.socket, veh: FakeVehicle) -> list[Any]:
    out: list[Any] = []
    while True:
        try:
            data = s.recv(4096)
        except BlockingIOError:
            return out
        out.extend(veh.decode([data]))


async def _run() -> tuple[int, list[Any], list[Any], list[LinkEvent], int]:
    events: list[LinkEvent] = []
    cfg = EndpointConfig(vehicle_sysid=1, heartbeat_interval_s=0.1, telemetry=())
    link = MavlinkLink(cfg, "udpin:127.0.0.1:0", events.append)
    real_s, fake_s = _sock(), _sock()
    real, fake = FakeVehicle(1), FakeVehicle(1)
    got_real: list[Any] = []
    got_fake: list[Any] = []
    try:
        async with link:
            assert link.local_address is not None
            dest = link.local_address
            real_s.sendto(real.heartbeat(), dest)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 5.0
            while loop.time() < deadline and not any(
                isinstance(e, LinkEstablished) for e in events
            ):
                await asyncio.sleep(0.01)
            for i in range(2000):  # the attacker floods; the vehicle beats every 100
                fake_s.sendto(fake.heartbeat(), dest)
                if i % 100 == 0:
                    real_s.sendto(real.heartbeat(), dest)
                    await asyncio.sleep(0.005)
            link.send_command(cmds.arm())
            deadline = loop.time() + 5.0
            while loop.time() < deadline:
                got_real += _drain(real_s, real)
                got_fake += _drain(fake_s, fake)
                if any(m.get_type() == "COMMAND_LONG" for m in got_real):
                    break
                await asyncio.sleep(0.01)
            await asyncio.sleep(0.2)  # anything still in flight to the attacker
            got_fake += _drain(fake_s, fake)
            spoofed = link.endpoint.stats.spoofed
            unsent = link.unsent_frames
    finally:
        real_s.close()
        fake_s.close()
    return spoofed, got_real, got_fake, events, unsent


def test_udpin_sends_only_to_the_locked_vehicle() -> None:
    spoofed, got_real, got_fake, events, _ = asyncio.run(_run())
    assert any(m.get_type() == "COMMAND_LONG" for m in got_real)
    assert any(m.get_type() == "HEARTBEAT" for m in got_real)
    assert got_fake == []  # not one frame to the second sender
    assert 1000 <= spoofed <= 2000  # loopback may drop some of a flood
    firsts = [e for e in events if isinstance(e, VehicleSpoofed) and e.first]
    assert len(firsts) == 1 and firsts[0].source.startswith("127.0.0.1:")
