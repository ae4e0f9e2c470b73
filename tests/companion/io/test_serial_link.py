"""The companion's vehicle link over a serial device: a pseudo-terminal pair with the sans-IO
mock vehicle behind the master end (``tests.companion.io.pty_vehicle``)."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from typing import Any

import pytest

from companion.io.mavlink_udp import MavlinkLink
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, LinkEvent, MessageReceived
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from tests.companion.io.pty_vehicle import PtyVehicle


def config() -> EndpointConfig:
    """Vehicle 1; the mock's clock runs at x4 so its 1 Hz heartbeat arrives at 4 Hz: lost after
    1 s of silence is the real rule (3 heartbeats) at the same pace."""
    return EndpointConfig(vehicle_sysid=1, lost_after_s=1.0, heartbeat_interval_s=0.25)


async def _wait_for(pred: Any, timeout_s: float = 10.0) -> None:
    async def loop() -> None:
        while not pred():
            await asyncio.sleep(0.01)

    await asyncio.wait_for(loop(), timeout_s)


def _types(events: list[LinkEvent]) -> set[str]:
    return {e.type for e in events if isinstance(e, MessageReceived)}


@pytest.mark.parametrize("form", ["serial:{}:921600", "{},57600"])
async def test_companion_flies_the_mock_over_a_pty(tmp_path: Path, form: str) -> None:
    dev = tmp_path / "ttyACM0"
    events: list[LinkEvent] = []
    async with PtyVehicle(dev) as veh:
        link = MavlinkLink(config(), form.format(dev), events.append, reconnect_s=0.1)
        async with link:
            assert link.where.scheme == "serial" and link.where.device == str(dev)
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            # the requested telemetry arrives (SET_MESSAGE_INTERVAL went out over the pty)
            await _wait_for(lambda: {"GLOBAL_POSITION_INT", "SYS_STATUS"} <= _types(events))
            acc = await asyncio.wait_for(link.command(cmds.change_speed(6.0)), 10.0)
            assert acc.spec.command == 178
            assert veh.vehicle.stats.messages_in > 0
            assert veh.vehicle.stats.as_dict()["bad_frames"] == 0
            assert link.endpoint.stats.bad_frames == 0


async def test_stream_framing_across_arbitrary_chunks_and_garbage(tmp_path: Path) -> None:
    dev = tmp_path / "ttyUSB0"
    events: list[LinkEvent] = []
    async with PtyVehicle(dev, max_chunk=7, garbage_every=5, seed=3) as veh:
        link = MavlinkLink(config(), f"serial:{dev}:115200", events.append, reconnect_s=0.1)
        async with link:
            await _wait_for(lambda: link.endpoint.stats.frames_in >= 200)
            acc = await asyncio.wait_for(link.command(cmds.change_speed(5.0)), 10.0)
            assert acc.spec.command == 178
            stats = link.endpoint.stats
            assert veh.garbage_bytes_sent > 0
            assert stats.skipped_bytes > 0  # the garbage was seen and skipped ...
            assert stats.bad_frames == 0  # ... and no frame was lost to it or to the cuts
            assert stats.skipped_bytes <= veh.garbage_bytes_sent


async def test_device_unplugged_and_back(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    dev = tmp_path / "serial-by-id"
    events: list[LinkEvent] = []
    caplog.set_level(logging.INFO, logger="companion.io")
    async with PtyVehicle(dev) as veh:
        link = MavlinkLink(config(), f"serial:{dev}:921600", events.append, reconnect_s=0.1)
        async with link:
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
            veh.unplug()  # EIO on the companion's reads; the symlink is gone
            await _wait_for(lambda: any(isinstance(e, LinkLost) for e in events))
            await asyncio.sleep(0.5)  # several re-open attempts against a missing device
            veh.plug()
            await _wait_for(lambda: any(isinstance(e, LinkRecovered) for e in events))
            rec = next(e for e in events if isinstance(e, LinkRecovered))
            assert rec.gap.duration_s >= 1.0
            assert link.reconnects >= 1
            n = len(events)
            await _wait_for(lambda: sum(isinstance(e, MessageReceived) for e in events[n:]) >= 5)
            acc = await asyncio.wait_for(link.command(cmds.change_speed(4.0)), 10.0)
            assert acc.spec.command == 178
    lines = [r.getMessage() for r in caplog.records if r.name.startswith("companion.io")]
    assert any("lost (read error" in ln or "lost (device closed" in ln for ln in lines)
    not_found = [ln for ln in lines if "not found" in ln]
    assert len(not_found) == 1  # one line per change of state, not one per attempt
    assert any("re-opened" in ln for ln in lines)


async def test_missing_device_at_start_is_waited_for(tmp_path: Path) -> None:
    dev = tmp_path / "later"
    events: list[LinkEvent] = []
    link = MavlinkLink(config(), f"serial:{dev}:921600", events.append, reconnect_s=0.1)
    async with link:
        await asyncio.sleep(0.2)
        async with PtyVehicle(dev):
            await _wait_for(lambda: any(isinstance(e, LinkEstablished) for e in events))
        assert link.reconnects >= 1


async def test_a_busy_device_is_a_one_line_error(tmp_path: Path) -> None:
    from companion.io.serial_port import SerialPortError

    dev = tmp_path / "ttyS0"
    async with PtyVehicle(dev):
        first = MavlinkLink(config(), f"{dev},921600", lambda e: None)
        async with first:
            second = MavlinkLink(config(), f"{dev},921600", lambda e: None)
            with pytest.raises(SerialPortError, match="is busy: another program") as info:
                await second.start()
            await second.close()
            assert "\n" not in str(info.value)
