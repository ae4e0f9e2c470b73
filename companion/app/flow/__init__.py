"""Per-autopilot flight flows, chosen from HEARTBEAT.autopilot (:func:`flow_for`).

3 (MAV_AUTOPILOT_ARDUPILOTMEGA) -> :class:`~companion.app.flow.ardupilot.ArduPilotFlow`;
12 (MAV_AUTOPILOT_PX4) -> :class:`~companion.app.flow.px4.Px4Flow`; anything else (or not yet
known) -> :class:`~companion.app.flow.base.GenericFlow`. AUTOPILOT_VERSION capabilities refine
each flow as it flies (read from the :class:`~companion.app.autopilot.AutopilotIdentity` passed
to every call). MAVLink common.xml HEARTBEAT / MAV_AUTOPILOT / MAV_PROTOCOL_CAPABILITY.
"""

from __future__ import annotations

from companion.app.flow.ardupilot import ArduPilotFlow
from companion.app.flow.base import Action, FlightFlow, GenericFlow
from companion.app.flow.px4 import Px4Flow
from companion.mavlink.modes import MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4

__all__ = ["Action", "ArduPilotFlow", "FlightFlow", "GenericFlow", "Px4Flow", "flow_for"]


def flow_for(autopilot: int | None) -> FlightFlow:
    """A fresh flow for a HEARTBEAT ``autopilot`` value (its fallbacks not yet learnt)."""
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ArduPilotFlow()
    if autopilot == MAV_AUTOPILOT_PX4:
        return Px4Flow()
    return GenericFlow()
