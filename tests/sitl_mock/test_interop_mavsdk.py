"""MAVSDK-Python 4.x (the native binding, libcmavsdk via ctypes) flies mock vehicles on loopback."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Any, TypeVar

import pytest

from companion.core.skyway import haversine_m, offset_deg
from sitl_mock.modes import Autopilot
from sitl_mock.server import Swarm
from sitl_mock.vehicle import Phase
from tests.sitl_mock.swarm_fixture import running_swarm

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

T = TypeVar("T")
TIMEOUT_S = 20.0


async def first(gen: AsyncIterator[T]) -> T:
    """First item of a MAVSDK subscription, bounded."""

    async def take() -> T:
        async for item in gen:
            return item
        raise AssertionError("subscription ended")

    try:
        return await asyncio.wait_for(take(), TIMEOUT_S)
    finally:
        await gen.aclose()  # type: ignore[attr-defined]


async def until(predicate: Any, swarm_timeout_s: float = TIMEOUT_S) -> None:
    async def poll() -> None:
        while not predicate():
            await asyncio.sleep(0.05)

    await asyncio.wait_for(poll(), swarm_timeout_s)


async def connect(port: int) -> tuple[Mavsdk, Any]:
    md = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await asyncio.wait_for(md.add_any_connection(f"udpin://127.0.0.1:{port}"), TIMEOUT_S)
    system = await md.first_autopilot(timeout_s=TIMEOUT_S)
    assert system is not None, "MAVSDK found no autopilot"
    return md, system


async def armable(tel: TelemetryAsync) -> None:
    """Wait (bounded) until MAVSDK's health says the vehicle may arm, as MAVSDK's examples do."""

    async def wait() -> None:
        async for h in tel.subscribe_health():
            if h.is_armable and h.is_global_position_ok and h.is_home_position_ok:
                return

    await asyncio.wait_for(wait(), TIMEOUT_S)


async def fly_one(swarm: Swarm, index: int, north_m: float) -> None:
    vehicle = swarm.vehicles[index]
    md, system = await connect(swarm.config.base_port + index)
    try:
        assert await system.get_system_id() == vehicle.sysid
        tel, act = TelemetryAsync(system), ActionAsync(system)
        battery = await first(tel.subscribe_battery())
        assert battery.remaining_percent == pytest.approx(vehicle.battery.remaining_pct, abs=1.0)
        pos = await first(tel.subscribe_position())
        s = vehicle.state()
        assert haversine_m(pos.latitude_deg, pos.longitude_deg, s.lat_deg, s.lon_deg) < 1.0
        await armable(tel)  # the mock's pre-arm period (GPS fix, EKF) ends first
        await asyncio.wait_for(act.arm(), TIMEOUT_S)
        assert vehicle.armed
        await asyncio.wait_for(act.set_takeoff_altitude(12.0), TIMEOUT_S)
        await asyncio.wait_for(act.takeoff(), TIMEOUT_S)
        await until(lambda: vehicle.phase is Phase.AIRBORNE)
        assert vehicle.pm.up_m == pytest.approx(12.0, abs=0.5)
        lat, lon = offset_deg(pos.latitude_deg, pos.longitude_deg, north_m, 0.0)
        await asyncio.wait_for(act.goto_location(lat, lon, pos.absolute_altitude_m + 20.0, 0), 20)
        await asyncio.wait_for(act.set_current_speed(7.0), TIMEOUT_S)
        await until(lambda: vehicle.pm.ground_speed_m_s > 6.9)
        vel = await first(tel.subscribe_velocity_ned())
        assert vel.north_m_s == pytest.approx(7.0, abs=0.3) and abs(vel.east_m_s) < 0.3
        att = await first(tel.subscribe_attitude_euler())
        assert att.pitch_deg < 0.0  # nose down flying forward
        await until(lambda: vehicle.pm.ground_speed_m_s < 0.1 and vehicle.pm.north_m > 10.0, 60)
        s = vehicle.state()
        assert haversine_m(s.lat_deg, s.lon_deg, lat, lon) < 1.0
        assert s.rel_alt_m == pytest.approx(20.0, abs=0.2)
        assert vehicle.stats.unsupported_command == 0
    finally:
        md.destroy()


@pytest.mark.parametrize("autopilot", [Autopilot.ARDUPILOT, Autopilot.PX4])
async def test_mavsdk_reads_telemetry_and_flies(autopilot: Autopilot) -> None:
    async with running_swarm(count=1, speedup=10.0, autopilot=autopilot) as swarm:
        await fly_one(swarm, 0, north_m=150.0)


async def test_two_vehicles_each_reachable_by_its_own_mavsdk() -> None:
    async with running_swarm(count=2, speedup=10.0) as swarm:
        await asyncio.gather(fly_one(swarm, 0, 120.0), fly_one(swarm, 1, 60.0))
        a, b = swarm.vehicles
        assert a.pm.north_m == pytest.approx(120.0, abs=1.0)
        assert b.pm.north_m == pytest.approx(60.0, abs=1.0)


@pytest.mark.parametrize(
    ("autopilot", "sysid_param", "cruise_param"),
    [(Autopilot.ARDUPILOT, "SYSID_THISMAV", "WPNAV_SPEED"), (Autopilot.PX4, "MAV_SYS_ID",
      "MPC_XY_CRUISE")],
)  # fmt: skip
async def test_mavsdk_param_plugin_reads_typed_params(
    autopilot: Autopilot, sysid_param: str, cruise_param: str
) -> None:
    """ArduPilot's C-cast and PX4's bytewise integer encoding, as MAVSDK decodes them."""
    async with running_swarm(count=1, speedup=10.0, autopilot=autopilot) as swarm:
        md, system = await connect(swarm.config.base_port)
        try:
            param = ParamAsync(system)
            sysid = await asyncio.wait_for(param.get_param_int(sysid_param), TIMEOUT_S)
            assert sysid == swarm.vehicles[0].sysid
            cruise = await asyncio.wait_for(param.get_param_float(cruise_param), TIMEOUT_S)
            assert cruise == pytest.approx(swarm.vehicles[0].params.get(cruise_param))
            if autopilot is Autopilot.ARDUPILOT:
                check = await asyncio.wait_for(param.get_param_int("ARMING_CHECK"), TIMEOUT_S)
                assert check == 1
        finally:
            md.destroy()
