"""PX4 flight flow: Takeoff mode, DO_REPOSITION in Hold with AMSL altitudes, NAV_LAND (pure).

What PX4 and MAVSDK (``ActionImpl``) do, and what the flow sends:

* **Takeoff.** NAV_TAKEOFF as COMMAND_LONG; PX4 switches to Takeoff mode (AUTO.TAKEOFF), climbs
  and then holds (AUTO.LOITER). PX4 reads param7 as an altitude above mean sea level and NaN
  in p4 (yaw) and p5/p6 (lat/lon) as "current" (PX4 User Guide, *Takeoff Mode*; PX4
  ``Commander`` / ``Navigator`` takeoff handling). The flow sends p7 = home AMSL + the wanted
  height above home (home from GLOBAL_POSITION_INT ``alt - relative_alt``) and waits until home
  is known. Params PX4 does not use are NaN, as MAVSDK sends them to PX4
  (``MavlinkCommandSender::maybe_reserved``).
* **Go-to.** MAVSDK ``ActionImpl::goto_location``: DO_REPOSITION as COMMAND_INT in
  MAV_FRAME_GLOBAL_INT with ``z`` the AMSL altitude, p4 yaw; PX4 flies it in Hold mode
  (AUTO.LOITER; p2 = MAV_DO_REPOSITION_FLAGS_CHANGE_MODE switches there). p1 is the ground
  speed, p3/p4 NaN (keep heading). Before home is known, GLOBAL_RELATIVE_ALT_INT. Speed by
  DO_CHANGE_SPEED p1 = 1, p2 m/s, p3 -1.
* **Landing.** NAV_LAND (MAVSDK ``ActionImpl::land``: p4 NaN) at the pad's lat/lon; PX4 lands
  in Land mode (AUTO.LAND). If NAV_LAND is refused, DO_SET_MODE AUTO.LAND.
* **Modes.** PX4 ``custom_mode`` is ``main << 16 | sub << 24`` (``px4_custom_mode.h``);
  DO_SET_MODE takes p1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, p2 the main mode, p3 the sub mode
  (:func:`px4_set_mode`).
"""

from __future__ import annotations

import math
from typing import Final

from companion.app.autopilot import CAP_COMMAND_INT, AutopilotIdentity
from companion.app.flow.base import Action, FlightFlow, set_mode
from companion.link import commands as cmds
from companion.link.commands import CommandSpec
from companion.mavlink.modes import MAV_AUTOPILOT_PX4, custom_mode_of

__all__ = ["Px4Flow", "px4_set_mode"]

NAN = math.nan
MAV_FRAME_GLOBAL_INT: Final = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: Final = 6
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: Final = 1.0
_QUAD: Final = 2


def px4_set_mode(name: str) -> CommandSpec:
    """DO_SET_MODE for a PX4 mode name (``AUTO.LAND``): p2 main mode, p3 sub mode, NaN after.

    Examples
    --------
    >>> px4_set_mode("AUTO.LAND").params[:3]
    (1.0, 4.0, 6.0)
    """
    custom = custom_mode_of(MAV_AUTOPILOT_PX4, _QUAD, name)
    main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    return set_mode(float(main), float(sub), NAN)


class Px4Flow(FlightFlow):
    """PX4 as it really behaves (see the module docstring)."""

    name = "px4"

    def __init__(self) -> None:
        self.land_by_mode = False

    def takeoff(self, alt_rel_m: float, ident: AutopilotIdentity) -> list[Action]:
        """NAV_TAKEOFF with p7 AMSL (empty until home's AMSL altitude is known)."""
        if not alt_rel_m > 0:
            raise ValueError(f"takeoff altitude must be positive (got {alt_rel_m})")
        if ident.home_amsl_m is None:
            return []
        amsl = ident.home_amsl_m + alt_rel_m
        return [CommandSpec(cmds.MAV_CMD_NAV_TAKEOFF, (NAN, NAN, NAN, NAN, NAN, NAN, amsl))]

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
        """DO_CHANGE_SPEED + DO_REPOSITION (GLOBAL_INT, AMSL) flown in Hold."""
        if ident.home_amsl_m is None:
            frame, z = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, alt_rel_m
        else:
            frame, z = MAV_FRAME_GLOBAL_INT, ident.home_amsl_m + alt_rel_m
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            raise ValueError(f"bad position lat={lat_deg} lon={lon_deg}")
        params = (speed_m_s, MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, NAN, NAN, lat_deg, lon_deg, z)
        use_int = ident.has_capability(CAP_COMMAND_INT) is not False
        spec = CommandSpec(cmds.MAV_CMD_DO_REPOSITION, params, use_int=use_int, frame=frame)
        return [spec] if refresh else [cmds.change_speed(speed_m_s), spec]

    def land(self, lat_deg: float, lon_deg: float, ident: AutopilotIdentity) -> list[Action]:
        """NAV_LAND at the pad (p4 NaN: keep yaw; p7 NaN), or AUTO.LAND once refused."""
        if self.land_by_mode:
            return [] if ident.mode == "AUTO.LAND" else [px4_set_mode("AUTO.LAND")]
        return [CommandSpec(cmds.MAV_CMD_NAV_LAND, (NAN, NAN, NAN, NAN, lat_deg, lon_deg, NAN))]

    def refused(self, spec: CommandSpec, result: int | None) -> bool:
        """NAV_LAND refused -> Land mode by DO_SET_MODE."""
        if spec.command == cmds.MAV_CMD_NAV_LAND and result is not None:
            changed = not self.land_by_mode
            self.land_by_mode = True
            return changed
        return False
