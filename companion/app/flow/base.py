"""The flight-flow interface and the generic MAVLink flow (pure).

A flight flow says *how* the pilot's steps (arm, take off, go to a point, land) are spoken to one
autopilot: which commands, in which mode, with which parameters and frames. The pilot
(:mod:`companion.app.pilot`) decides *when*; every flow method returns the
:data:`Action` objects to send now (a :class:`~companion.link.commands.CommandSpec`, or a
:class:`~companion.link.setpoints.PositionTarget` message).

:class:`GenericFlow` is used for an autopilot the companion has no flow for (HEARTBEAT.autopilot
other than 3 ArduPilot / 12 PX4): the commands exactly as MAVLink common.xml defines them
(COMPONENT_ARM_DISARM; NAV_TAKEOFF with NaN yaw/lat/lon, "use current", and p7 the altitude
above home; DO_CHANGE_SPEED; DO_REPOSITION as COMMAND_INT in GLOBAL_RELATIVE_ALT_INT with p4 NaN,
"keep yaw"; NAV_LAND at a position) — the flow the companion used for every vehicle before.
When AUTOPILOT_VERSION says the vehicle has no COMMAND_INT, DO_REPOSITION goes as COMMAND_LONG.
"""

from __future__ import annotations

from dataclasses import replace

from companion.app.autopilot import CAP_COMMAND_INT, AutopilotIdentity
from companion.link import commands as cmds
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget

__all__ = ["MAV_CMD_DO_SET_MODE", "Action", "FlightFlow", "GenericFlow", "set_mode"]

Action = CommandSpec | PositionTarget
"""What a flow returns: a command (retried by the sender) or a setpoint message."""

MAV_CMD_DO_SET_MODE = 176
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1.0


def set_mode(main: float, sub: float = 0.0, unused: float = 0.0) -> CommandSpec:
    """MAV_CMD_DO_SET_MODE: p1 MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, p2 custom (main) mode, p3 sub
    mode; ``unused`` fills p4..p7."""
    u = unused
    return CommandSpec(
        MAV_CMD_DO_SET_MODE, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub, u, u, u, u)
    )


class FlightFlow:
    """How one autopilot is flown (the base class is the generic MAVLink flow)."""

    name = "generic"
    arrive_m = 3.0
    """Within this of the last node (and slow) the pilot lands."""

    @property
    def streams_setpoints(self) -> bool:
        """The go-to is a setpoint stream the pilot must re-send periodically."""
        return False

    def arm(self, ident: AutopilotIdentity) -> list[Action]:
        """Commands that arm the vehicle (ready for :meth:`takeoff`)."""
        return [cmds.arm()]

    def takeoff(self, alt_rel_m: float, ident: AutopilotIdentity) -> list[Action]:
        """Commands that take off to ``alt_rel_m`` above home (empty: wait)."""
        return [cmds.takeoff(alt_rel_m)]

    def goto(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_rel_m: float,
        speed_m_s: float,
        ident: AutopilotIdentity,
        *,
        refresh: bool = False,
    ) -> list[Action]:
        """Fly to a point at ``speed_m_s`` (``refresh``: only re-state the target)."""
        spec = cmds.reposition(lat_deg, lon_deg, alt_rel_m, speed_m_s=speed_m_s)
        if ident.has_capability(CAP_COMMAND_INT) is False:
            spec = replace(spec, use_int=False)
        return [spec] if refresh else [cmds.change_speed(speed_m_s), spec]

    def land(self, lat_deg: float, lon_deg: float, ident: AutopilotIdentity) -> list[Action]:
        """Land at (or, once there, where it is near) the pad."""
        return [cmds.land(lat_deg, lon_deg)]

    def refused(self, spec: CommandSpec, result: int | None) -> bool:
        """A command of this flow finally failed; True if the flow changed how it flies (the
        pilot then re-sends at once, the new way)."""
        return False


class GenericFlow(FlightFlow):
    """The generic MAVLink flow (see the module docstring)."""
