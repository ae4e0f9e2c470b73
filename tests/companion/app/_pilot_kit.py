"""Helpers to drive the pure pilot and its flows with scripted autopilot answers (no mock)."""

from __future__ import annotations

from typing import Any

from companion.app.autopilot import AutopilotIdentity
from companion.app.flow import Action
from companion.app.pilot import Pilot, Stage
from companion.app.protocol import PlannedLeg
from companion.app.vehicle import VehicleView
from companion.core.skyway import default_network
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget
from companion.mavlink.dialect import mavlink2
from companion.mavlink.modes import custom_mode_of

M = mavlink2
NET = default_network()
AP = M.MAV_AUTOPILOT_ARDUPILOTMEGA
PX4 = M.MAV_AUTOPILOT_PX4
QUAD = M.MAV_TYPE_QUADROTOR
LEG = PlannedLeg(0, (0, 18), ((500.0, 20.0),), 0.0, "maintain", "r", 100.0)
"""One leg, node 0 -> node 18, no wait."""


def heartbeat(autopilot: int, mode: str, *, armed: bool = False) -> Any:
    """An autopilot HEARTBEAT in ``mode`` (a name of :mod:`companion.mavlink.modes`)."""
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    custom = custom_mode_of(autopilot, QUAD, mode)
    return M.MAVLink_heartbeat_message(QUAD, autopilot, base, custom, M.MAV_STATE_STANDBY, 3)


def version(capabilities: int) -> Any:
    """AUTOPILOT_VERSION with ``capabilities``."""
    return M.MAVLink_autopilot_version_message(
        capabilities, 0x04000000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1
    )


def position(lat_deg: float, lon_deg: float, rel_m: float, home_amsl_m: float = 10.0) -> Any:
    """GLOBAL_POSITION_INT at a point ``rel_m`` above a home ``home_amsl_m`` AMSL."""
    return M.MAVLink_global_position_int_message(
        1000, round(lat_deg * 1e7), round(lon_deg * 1e7), round((home_amsl_m + rel_m) * 1000),
        round(rel_m * 1000), 0, 0, 0, 0,
    )  # fmt: skip


def identity(autopilot: int, mode: str, *, home_amsl_m: float | None = 10.0) -> AutopilotIdentity:
    """An identity that has seen a HEARTBEAT (and a position, unless ``home_amsl_m`` is None)."""
    ident = AutopilotIdentity()
    ident.on_message(heartbeat(autopilot, mode), 1)
    if home_amsl_m is not None:
        n0 = NET.node(0)
        ident.on_message(position(n0.lat_deg, n0.lon_deg, 0.0, home_amsl_m), 1)
    return ident


def set_mode_of(ident: AutopilotIdentity, mode: str) -> None:
    """The vehicle reports ``mode`` in its next HEARTBEAT."""
    assert ident.autopilot is not None
    ident.on_message(heartbeat(ident.autopilot, mode), 1)


def ground_view(node: int = 0) -> VehicleView:
    """On the ground, disarmed, at ``node``."""
    v = VehicleView()
    v.vehicle_s = 0.0
    n = NET.node(node)
    v.lat_deg, v.lon_deg = n.lat_deg, n.lon_deg
    v.landed_state = M.MAV_LANDED_STATE_ON_GROUND
    return v


def fly_to_cruise(pilot: Pilot, v: VehicleView, alt_m: float) -> None:
    """The vehicle is airborne at ``alt_m`` above home (after a takeoff)."""
    v.armed = True
    v.landed_state, v.rel_alt_m = M.MAV_LANDED_STATE_IN_AIR, alt_m


def commands(acts: list[Action]) -> list[CommandSpec]:
    """The commands among ``acts``."""
    return [a for a in acts if isinstance(a, CommandSpec)]


def names(acts: list[Action]) -> list[str]:
    """``DO_SET_MODE`` style names of ``acts`` (a setpoint: ``SET_POSITION_TARGET_GLOBAL_INT``)."""
    out = []
    for a in acts:
        if isinstance(a, PositionTarget):
            out.append("SET_POSITION_TARGET_GLOBAL_INT")
        else:
            out.append(a.name.removeprefix("MAV_CMD_"))
    return out


def stage(p: Pilot) -> Stage:
    """The pilot's stage (defeats mypy's narrowing across steps)."""
    return p.stage
