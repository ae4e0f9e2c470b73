"""Synthetic swarm telemetry, encoded with pymavlink's codec: for tests and the fleet benchmark.

:func:`swarm_frames` yields what ``n_vehicles`` ArduCopter vehicles (each with a companion on
component 191) send in ``duration_s`` seconds at typical default stream rates. Pure: time is
simulated; frames carry ``timestamp_us`` from ``start_us``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink.dialect import mavlink2
from groundlink.tlog import Frame, StreamParser, encode_record

RATES_HZ: Final = {
    "HEARTBEAT": 1,
    "SYS_STATUS": 2,
    "BATTERY_STATUS": 2,
    "GPS_RAW_INT": 2,
    "GLOBAL_POSITION_INT": 4,
    "VFR_HUD": 4,
    "ATTITUDE": 10,
    "LOCAL_POSITION_NED": 4,
    "SCALED_PRESSURE": 2,
    "COMPANION": 1,
}
"""Messages per second per vehicle (ArduPilot's usual SRx defaults, companion status at 1 Hz)."""


@dataclass(frozen=True)
class SwarmSpec:
    """What to synthesise."""

    n_vehicles: int = 50
    duration_s: float = 10.0
    start_us: int = 1_700_000_000_000_000
    mavlink1_every: int = 0
    """Every k-th vehicle speaks MAVLink 1 (0: all MAVLink 2)."""
    failing_sysids: tuple[int, ...] = ()
    """Vehicles whose companion reports a soft failure (DLS > 0, TTF, STATUSTEXT)."""
    low_battery_sysids: tuple[int, ...] = ()


class _Sender:
    def __init__(self, sysid: int, compid: int, v1: bool) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.v1 = v1
        self.seq = 0

    def pack(self, msg: Any) -> bytes:
        self.mav.seq = self.seq
        self.seq = (self.seq + 1) & 0xFF
        return bytes(msg.pack(self.mav, force_mavlink1=self.v1))


def _vehicle_messages(
    sysid: int, k: int, t_s: float, spec: SwarmSpec, tick_hz: int
) -> Iterator[tuple[str, Any]]:
    """(component, message) pairs due at tick ``k`` of a ``tick_hz`` scheduler."""
    m = mavlink2
    battery = 95.0 - 0.5 * t_s
    if sysid in spec.low_battery_sysids:
        battery = 12.0
    phase = sysid * 0.7
    for name, hz in RATES_HZ.items():
        if k % (tick_hz // hz):
            continue
        if name == "HEARTBEAT":
            yield (
                "ap",
                m.MAVLink_heartbeat_message(
                    m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 128 | 1, 3, 4, 3
                ),
            )
        elif name == "SYS_STATUS":
            yield (
                "ap",
                m.MAVLink_sys_status_message(
                    0, 0, 0, 500, int(15800 - 20 * t_s), 1250, int(battery), 0, 0, 0, 0, 0, 0
                ),
            )
        elif name == "BATTERY_STATUS":
            volts = [3950, 3950, 3950, 3950] + [65535] * 6
            yield (
                "ap",
                m.MAVLink_battery_status_message(0, 1, 1, 2500, volts, 1250, -1, -1, int(battery)),
            )
        elif name == "GPS_RAW_INT":
            yield (
                "ap",
                m.MAVLink_gps_raw_int_message(
                    int(t_s * 1e6), 3, -338000000, 1512000000, 50000, 90, 120, 800, 0, 12
                ),
            )
        elif name == "GLOBAL_POSITION_INT":
            yield (
                "ap",
                m.MAVLink_global_position_int_message(
                    int(t_s * 1000),
                    -338000000 + sysid * 100,
                    1512000000,
                    50000,
                    30000,
                    800,
                    0,
                    0,
                    9000,
                ),
            )
        elif name == "VFR_HUD":
            yield "ap", m.MAVLink_vfr_hud_message(8.2, 8.0 + 0.1 * sysid, 90, 45, 30.0, 0.1)
        elif name == "ATTITUDE":
            yield (
                "ap",
                m.MAVLink_attitude_message(
                    int(t_s * 1000), 0.05 * math.sin(t_s + phase), 0.02, 1.57, 0.01, 0.0, 0.0
                ),
            )
        elif name == "LOCAL_POSITION_NED":
            yield (
                "ap",
                m.MAVLink_local_position_ned_message(
                    int(t_s * 1000), 80 * t_s, 0.0, -30.0, 8.0, 0.0, 0.0
                ),
            )
        elif name == "SCALED_PRESSURE":
            yield "ap", m.MAVLink_scaled_pressure_message(int(t_s * 1000), 1009.5, 0.1, 2150)
        elif name == "COMPANION":
            yield (
                "cc",
                m.MAVLink_heartbeat_message(
                    m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3
                ),
            )
            failing = sysid in spec.failing_sysids
            values = {
                "TTF": 42.0 if failing else -1.0,
                "UPTIME": 15.0 if failing else -1.0,
                "DLS": 0.14 if failing else 0.0,
                "SLS": 0.14 if failing else 0.0,
                "SPEED_CMD": 9.5 if failing else 10.0,
                # mission progress: leg 2 of 3 towards node 7, on the mission clock
                "LEG": 2.0,
                "LEGS": 3.0,
                "NEXT_NODE": 7.0,
                "NODE_DIST": 1200.0 - 8.0 * t_s,
                "MISSION_S": 300.0 + t_s,
                "ETA_S": 840.0,
                "LEG_ETA": 450.0,
                "WIN_ST": 700.0,
                "WIN_ET": 900.0,
            }
            if failing and k % (5 * tick_hz) == 0:
                yield "cc", m.MAVLink_named_value_int_message(int(t_s * 1000), b"EVENT", 1)
            for key, value in values.items():
                yield (
                    "cc",
                    m.MAVLink_named_value_float_message(int(t_s * 1000), key.encode(), value),
                )
            if failing and k % (5 * tick_hz) == 0:
                yield "cc", m.MAVLink_statustext_message(4, b"soft failure predicted: TTF 42 s")


def swarm_frames(spec: SwarmSpec) -> Iterator[Frame]:
    """The frames of the whole swarm, in time order (interleaved per 10 Hz tick)."""
    tick_hz = 20
    senders: dict[tuple[int, str], _Sender] = {}
    parser = StreamParser()
    n_ticks = round(spec.duration_s * tick_hz)
    for k in range(n_ticks):
        t_s = k / tick_hz
        ts_us = spec.start_us + int(t_s * 1e6)
        for sysid in range(1, spec.n_vehicles + 1):
            v1 = spec.mavlink1_every > 0 and sysid % spec.mavlink1_every == 0
            for comp, msg in _vehicle_messages(sysid, k, t_s, spec, tick_hz):
                key = (sysid, comp)
                sender = senders.get(key)
                if sender is None:
                    compid = 1 if comp == "ap" else 191
                    sender = senders[key] = _Sender(sysid, compid, v1)
                yield from parser.feed(sender.pack(msg), ts_us)


def swarm_tlog(spec: SwarmSpec) -> bytes:
    """The synthetic swarm as tlog bytes."""
    return b"".join(encode_record(f.timestamp_us, f.raw) for f in swarm_frames(spec))
