"""A real pymavlink ``mavutil`` client flies a mock vehicle over UDP; tlogs read back."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from companion.core.skyway import haversine_m, offset_deg
from sitl_mock.server import Swarm
from tests.sitl_mock.swarm_fixture import running_swarm

pytestmark = pytest.mark.usefixtures("mavutil_v2")

M = mavutil.mavlink


def _recv(conn: Any, kind: str | list[str], cond: str | None = None, timeout: float = 20.0) -> Any:
    msg = conn.recv_match(type=kind, blocking=True, timeout=timeout, condition=cond)
    assert msg is not None, f"no {kind} within {timeout} s"
    return msg


def _ack(conn: Any, command: int) -> int:
    msg = conn.recv_match(
        type="COMMAND_ACK", blocking=True, timeout=5.0, condition=f"COMMAND_ACK.command=={command}"
    )
    assert msg is not None, f"no ACK for {command}"
    return int(msg.result)


def _fly(port: int, swarm: Swarm) -> dict[str, Any]:
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250)
    try:
        hb = conn.wait_heartbeat(timeout=10)
        assert hb is not None and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
        ts, tc = conn.target_system, conn.target_component
        conn.mav.command_long_send(ts, tc, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        assert _ack(conn, M.MAV_CMD_DO_SET_MODE) == M.MAV_RESULT_ACCEPTED  # GUIDED
        # as on a real ArduCopter: arming in GUIDED is refused until the GPS has a 3D fix
        conn.mav.command_long_send(ts, tc, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        texts: list[str] = []
        while (m := _recv(conn, ["STATUSTEXT", "COMMAND_ACK"])).get_type() == "STATUSTEXT":
            texts.append(m.text)  # the reasons come before the ACK
        early = m.result
        _recv(conn, "GPS_RAW_INT", "GPS_RAW_INT.fix_type >= 3")
        conn.mav.command_long_send(ts, tc, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert _ack(conn, M.MAV_CMD_COMPONENT_ARM_DISARM) == M.MAV_RESULT_ACCEPTED
        conn.mav.command_long_send(ts, tc, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 15)
        assert _ack(conn, M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED
        gp = _recv(conn, "GLOBAL_POSITION_INT", "GLOBAL_POSITION_INT.relative_alt > 14500")
        lat, lon = offset_deg(gp.lat / 1e7, gp.lon / 1e7, 0.0, 400.0)
        conn.mav.command_int_send(
            ts, tc, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
            -1, 1, 0, float("nan"), round(lat * 1e7), round(lon * 1e7), 25,
        )  # fmt: skip
        assert _ack(conn, M.MAV_CMD_DO_REPOSITION) == M.MAV_RESULT_ACCEPTED
        conn.mav.command_long_send(ts, tc, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 9.0, -1, 0, 0, 0, 0)
        assert _ack(conn, M.MAV_CMD_DO_CHANGE_SPEED) == M.MAV_RESULT_ACCEPTED
        hud = _recv(conn, "VFR_HUD", "VFR_HUD.groundspeed > 8.99")
        att = _recv(conn, "ATTITUDE")
        bat = _recv(conn, "BATTERY_STATUS")
        sys_status = _recv(conn, "SYS_STATUS")
        conn.mav.command_long_send(ts, tc, 4242, 0, 0, 0, 0, 0, 0, 0, 0)
        unsupported = _ack(conn, 4242)
        gp2 = _recv(conn, "GLOBAL_POSITION_INT", "abs(GLOBAL_POSITION_INT.vy) < 1")
        return {
            "early_arm": early,
            "prearm_texts": texts,
            "groundspeed": hud.groundspeed,
            "unsupported": unsupported,
            "moved_m": haversine_m(gp.lat / 1e7, gp.lon / 1e7, gp2.lat / 1e7, gp2.lon / 1e7),
            "alt_m": gp2.relative_alt / 1000.0,
            "pitch": att.pitch,
            "battery_pct": bat.battery_remaining,
            "current_a": bat.current_battery / 100.0,
            "voltage_v": sys_status.voltage_battery / 1000.0,
            "true_pct": swarm.vehicles[0].battery.remaining_pct,
        }
    finally:
        conn.close()


async def test_mavutil_client_flies_the_vehicle(tmp_path: Path) -> None:
    async with running_swarm(count=1, speedup=10.0, record_dir=tmp_path) as swarm:
        port = swarm.config.base_port
        out = await asyncio.wait_for(asyncio.to_thread(_fly, port, swarm), timeout=60.0)
    assert out["early_arm"] == M.MAV_RESULT_FAILED
    assert "PreArm: Need 3D Fix" in out["prearm_texts"]
    assert out["groundspeed"] <= 9.01
    assert out["unsupported"] == M.MAV_RESULT_UNSUPPORTED
    assert out["moved_m"] > 300.0
    assert 24.0 < out["alt_m"] < 26.0
    assert out["pitch"] < 0.0  # nose down while cruising
    assert out["true_pct"] - 1.0 <= out["battery_pct"] < 100  # read earlier, so higher
    assert out["current_a"] > 5.0 and 13.0 < out["voltage_v"] < 17.5
    # the tlog is readable by mavutil and its timestamps follow simulated time
    tlog = mavutil.mavlink_connection(str(tmp_path / "vehicle_1.tlog"))
    types: set[str] = set()
    stamps: list[float] = []
    while (m := tlog.recv_match()) is not None:
        types.add(m.get_type())
        stamps.append(m._timestamp)
    tlog.close()
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "COMMAND_LONG", "COMMAND_ACK"} <= types
    assert stamps == sorted(stamps)
    assert stamps[-1] - stamps[0] > 20.0  # tens of simulated seconds in a few wall seconds
    assert (tmp_path / "ground_truth.json").is_file()
