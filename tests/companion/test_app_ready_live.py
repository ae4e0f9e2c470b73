"""Live (loopback UDP): a vehicle that never gets its GPS fix makes ``companion run`` stop with
a one-line reason and a non-zero exit code, and the report records it."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path
from typing import Any

from companion.app.runtime import Companion
from companion.config import loads_config
from companion.mavlink.dialect import mavlink2 as M
from tests.companion import mavmsgs as mm
from tests.companion._app_harness import swarm_toml


class _FakeVehicle(asyncio.DatagramProtocol):
    """An ArduPilot-like autopilot on 127.0.0.1 that never gets a 3D fix (answers nothing)."""

    def __init__(self) -> None:
        self.transport: Any = None
        self.peer: Any = None
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.peer = addr

    def send(self, msg: Any) -> None:
        if self.transport is not None and self.peer is not None:
            self.transport.sendto(bytes(msg.pack(self.mav)), self.peer)

    async def run(self) -> None:
        k = 0
        while True:
            k += 1
            ms = 1000 + 100 * k
            self.send(M.MAVLink_heartbeat_message(2, 3, 0x51, 0, M.MAV_STATE_STANDBY, 3))
            self.send(M.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 9999, 9999, 0, 0, 0))
            self.send(M.MAVLink_global_position_int_message(ms, 407469220, -739712200, 0, 0,
                                                            0, 0, 0, 0))  # fmt: skip
            self.send(M.MAVLink_extended_sys_state_message(0, M.MAV_LANDED_STATE_ON_GROUND))
            s = mm.SENSORS
            self.send(M.MAVLink_sys_status_message(s, s, s, 0, 16000, 0, 100, 0, 0, 0, 0, 0, 0))
            self.send(M.MAVLink_ekf_status_report_message(mm.EKF_GOOD, 0, 0, 0, 0, 0))
            if k % 10 == 1:
                self.send(M.MAVLink_statustext_message(2, b"PreArm: Need 3D Fix"))
            await asyncio.sleep(0.1)


async def test_never_ready_exits_non_zero_with_the_reason(tmp_path: Path) -> None:
    loop = asyncio.get_running_loop()
    fake = _FakeVehicle()
    tr, _ = await loop.create_datagram_endpoint(lambda: fake, local_addr=("127.0.0.1", 0))
    port = tr.get_extra_info("sockname")[1]
    text = swarm_toml(1, (0.3,), 2, (30.0, 400.0), history_dir=tmp_path / "h", predictor="model")
    text = text.replace("telemetry_hz = 1", "telemetry_hz = 1\nready_timeout_s = 2")
    cfg = loads_config(text, "test.toml", tmp_path)
    lines: list[str] = []
    app = Companion(cfg, 1, run_dir=tmp_path / "run", say=lines.append,
                    vehicle_override=f"udpout:127.0.0.1:{port}",
                    peer_bind_override=("127.0.0.1", 0))  # fmt: skip
    sender = loop.create_task(fake.run())
    try:
        code = await asyncio.wait_for(app.run(30.0), 40.0)
    finally:
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await sender
        tr.close()
    assert code == 4, lines[-10:]
    err = [ln for ln in lines if ln.startswith("drone 1: error: ")]
    assert err == [
        "drone 1: error: drone 1 not ready after 2 s: GPS: no 3D fix (fix 1, 0 sats); "
        "autopilot: PreArm: Need 3D Fix"
    ]
    rep = json.loads((tmp_path / "run" / "companion1.json").read_text())
    assert rep["abort"] == err[0].removeprefix("drone 1: error: ")
    assert rep["readiness"]["stopped"] == rep["abort"] and rep["plan"]["legs"] == []
