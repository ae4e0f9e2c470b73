"""``sitl-mock --serial``: a vehicle's companion link on a pty, the ground station still on UDP."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from companion.core.skyway import default_network
from companion.io.mavlink_udp import MavlinkLink
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, LinkEvent, MessageReceived
from companion.link.health import LinkEstablished
from companion.mavlink.dialect import mavlink2
from sitl_mock.scenario import Scenario
from sitl_mock.serial_edge import SerialSpec, SerialSpecError, attach_serial, parse_serial_spec
from sitl_mock.server import Swarm, SwarmConfig
from tests.sitl_mock.swarm_fixture import free_udp_ports


def test_spec_forms() -> None:
    assert parse_serial_spec("1=pty") == SerialSpec(1, True)
    assert parse_serial_spec(" 3=PTY:/tmp/x ") == SerialSpec(3, True, Path("/tmp/x"))
    assert parse_serial_spec("2=serial:/dev/ttyS0:921600") == SerialSpec(
        2, False, None, "/dev/ttyS0", 921600
    )
    assert parse_serial_spec("2=/dev/ttyUSB0").baud == 57600
    for bad in ("pty", "x=pty", "1=", "0=pty", "1=udpin:1.2.3.4:5", "1=pty:", "1=/dev/x,fast"):
        with pytest.raises(SerialSpecError, match=r"^--serial"):
            parse_serial_spec(bad)


class Gcs(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True
        self.heartbeats: set[int] = set()

    def datagram_received(self, data: bytes, addr: Any) -> None:
        for m in self.rx.parse_buffer(data) or []:
            if m.get_type() == "HEARTBEAT":
                self.heartbeats.add(m.get_srcSystem())


async def _wait_for(pred: Any, timeout_s: float = 10.0) -> None:
    async def loop() -> None:
        while not pred():
            await asyncio.sleep(0.01)

    await asyncio.wait_for(loop(), timeout_s)


async def test_vehicle_two_on_a_pty_and_the_gcs_on_udp(tmp_path: Path) -> None:
    loop = asyncio.get_running_loop()
    gcs_tr, gcs = await loop.create_datagram_endpoint(Gcs, local_addr=("127.0.0.1", 0))
    gcs_port = gcs_tr.get_extra_info("sockname")[1]
    base = free_udp_ports(2)
    swarm = Swarm(
        SwarmConfig(
            count=2,
            network=default_network(),
            scenario=Scenario(),
            speedup=4.0,
            base_port=base,
            gcs=("127.0.0.1", gcs_port),
        )
    )
    await swarm.start()
    link_path = tmp_path / "mock2"
    links = await attach_serial(swarm, [parse_serial_spec(f"2=pty:{link_path}")])
    run = asyncio.create_task(swarm.run(duration_s=3600.0))
    events: list[LinkEvent] = []
    try:
        (serial,) = links
        assert link_path.is_symlink() and str(link_path.readlink()) == serial.path
        assert serial.path.startswith("/dev/pts/")
        assert f"serial:{link_path}:921600" in serial.describe()
        ep2 = swarm.endpoints[1]
        assert ("127.0.0.1", base + 1) not in ep2.fixed  # the companion moved to serial
        assert ("127.0.0.1", base) in swarm.endpoints[0].fixed
        cfg = EndpointConfig(vehicle_sysid=2, lost_after_s=1.0)
        companion = MavlinkLink(cfg, f"serial:{link_path}:921600", events.append)
        async with companion:
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            acc = await asyncio.wait_for(companion.command(cmds.change_speed(6.0)), 10.0)
            assert acc.spec.command == 178
            await _wait_for(lambda: gcs.heartbeats >= {1, 2})  # the ground still sees both
        got = {e.type for e in events if isinstance(e, MessageReceived)}
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "COMMAND_ACK"} <= got
        assert all(e.sysid == 2 for e in events if isinstance(e, MessageReceived))
        assert serial.frames_in > 0
        assert swarm.vehicles[1].stats.as_dict()["bad_frames"] == 0
    finally:
        swarm.stop()
        await asyncio.wait_for(run, 10.0)
        for link in links:
            link.close()
        gcs_tr.close()
    assert not link_path.exists() and not link_path.is_symlink()


async def test_unknown_vehicle_and_taken_link_path(tmp_path: Path) -> None:
    swarm = Swarm(
        SwarmConfig(
            count=1,
            network=default_network(),
            scenario=Scenario(),
            base_port=free_udp_ports(1),
            gcs=None,
        )
    )
    await swarm.start()
    try:
        with pytest.raises(SerialSpecError, match=r"vehicles 1\.\.1"):
            await attach_serial(swarm, [parse_serial_spec("2=pty")])
        with pytest.raises(SerialSpecError, match="twice"):
            await attach_serial(swarm, [parse_serial_spec("1=pty")] * 2)
        taken = tmp_path / "file"
        taken.write_text("x")
        with pytest.raises(OSError, match="not a symlink"):
            await attach_serial(swarm, [parse_serial_spec(f"1=pty:{taken}")])
    finally:
        swarm.close()


def test_cli_rejects_a_bad_serial_flag_in_one_line() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "sitl_mock.cli", "--serial", "pty", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--serial 'pty' must look like N=pty" in lines[0]
