"""Guided position setpoints sent as messages (not commands): SET_POSITION_TARGET_GLOBAL_INT.

A :class:`PositionTarget` is what a flight flow returns when the vehicle is steered by a
setpoint stream instead of MAV_CMD_DO_REPOSITION (older ArduCopter answers DO_REPOSITION with
UNSUPPORTED). It carries no target yet; :func:`position_target_message` builds the pymavlink
message for the edge, which fills in the vehicle's system id like it does for commands.

Sources
-------
ArduPilot dev docs, "Copter Commands in Guided Mode" (SET_POSITION_TARGET_GLOBAL_INT: frames
0/5 AMSL, 3/6 relative to home, 10/11 terrain; ``type_mask`` 0b110111111000 = 3576 "use
position"), https://ardupilot.org/dev/docs/copter-commands-in-guided-mode.html ;
MAVLink common.xml POSITION_TARGET_TYPEMASK.

Examples
--------
>>> t = PositionTarget(40.7, -74.0, 60.0)
>>> t.type_mask == POSITION_ONLY_TYPE_MASK == 3576
True
>>> t.lat_int, t.lon_int
(407000000, -740000000)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink.dialect import mavlink2

__all__ = ["POSITION_ONLY_TYPE_MASK", "PositionTarget", "position_target_message"]

MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: Final = 6
POSITION_ONLY_TYPE_MASK: Final = 0b110111111000
"""Ignore velocity (bits 3-5), acceleration (6-8), yaw (10) and yaw rate (11): position only."""


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """One SET_POSITION_TARGET_GLOBAL_INT setpoint (position only by default).

    Attributes
    ----------
    lat_deg, lon_deg : float
        Target position (WGS84 degrees).
    alt_m : float
        Altitude in ``frame`` (above home for GLOBAL_RELATIVE_ALT_INT).
    frame : int
        MAV_FRAME (default 6, GLOBAL_RELATIVE_ALT_INT).
    type_mask : int
        POSITION_TARGET_TYPEMASK bits of the fields to ignore.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    type_mask: int = POSITION_ONLY_TYPE_MASK

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"bad position lat={self.lat_deg} lon={self.lon_deg}")
        if not math.isfinite(self.alt_m):
            raise ValueError(f"altitude must be finite (got {self.alt_m})")

    @property
    def lat_int(self) -> int:
        """Latitude in degE7."""
        return round(self.lat_deg * 1e7)

    @property
    def lon_int(self) -> int:
        """Longitude in degE7."""
        return round(self.lon_deg * 1e7)


def position_target_message(
    target: PositionTarget, target_system: int, target_component: int, time_boot_ms: int
) -> Any:
    """The pymavlink SET_POSITION_TARGET_GLOBAL_INT message for ``target`` (0 in ignored fields).

    Parameters
    ----------
    target : PositionTarget
        The setpoint.
    target_system, target_component : int
        The vehicle's ids.
    time_boot_ms : int
        The sender's time since boot.
    """
    return mavlink2.MAVLink_set_position_target_global_int_message(
        time_boot_ms & 0xFFFFFFFF,
        target_system,
        target_component,
        target.frame,
        target.type_mask,
        target.lat_int,
        target.lon_int,
        target.alt_m,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )
