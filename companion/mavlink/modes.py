"""The one flight-mode table: ArduPilot and PX4 custom modes, both ways, and HEARTBEAT enum names.

ArduPilot reports its mode number in HEARTBEAT ``custom_mode``, numbered per vehicle class
(Copter, Plane, Rover, Sub, Antenna Tracker; the class follows ``MAV_TYPE``); PX4 packs
``main_mode << 16 | sub_mode << 24`` (``px4_custom_mode``). :func:`mode_name` decodes,
:func:`custom_mode_of` encodes (what a GCS sends in MAV_CMD_DO_SET_MODE param 2).

Examples
--------
>>> mode_name(MAV_AUTOPILOT_ARDUPILOTMEGA, 2, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
'GUIDED'
>>> mode_name(MAV_AUTOPILOT_ARDUPILOTMEGA, 1, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)
'AUTO'
>>> custom_mode_of(MAV_AUTOPILOT_PX4, 2, "AUTO.LAND")
100925440
>>> mode_name(MAV_AUTOPILOT_PX4, 2, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 100925440)
'AUTO.LAND'
>>> custom_mode_of(MAV_AUTOPILOT_ARDUPILOTMEGA, 2, "RTL")
6
"""

from __future__ import annotations

from typing import Final

from companion.mavlink.dialect import mavlink2

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: Final = 1
MAV_MODE_FLAG_SAFETY_ARMED: Final = 128
MAV_AUTOPILOT_ARDUPILOTMEGA: Final = 3
MAV_AUTOPILOT_INVALID: Final = 8
MAV_AUTOPILOT_PX4: Final = 12
MAV_TYPE_GCS: Final = 6
MAV_TYPE_ONBOARD_CONTROLLER: Final = 18

COPTER_MODES: Final = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD",
    17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
    22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
}  # fmt: skip
PLANE_MODES: Final = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB",
    7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF",
    14: "AVOID_ADSB", 15: "GUIDED", 17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND",
    21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO", 24: "THERMAL", 25: "LOITER_ALT_QLAND",
}  # fmt: skip
ROVER_MODES: Final = {
    0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE",
    8: "DOCK", 9: "CIRCLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED",
}  # fmt: skip
SUB_MODES: Final = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
    16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK",
}  # fmt: skip
TRACKER_MODES: Final = {
    0: "MANUAL", 1: "STOP", 2: "SCAN", 3: "SERVO_TEST", 10: "AUTO", 16: "INITIALISING",
}  # fmt: skip

_PLANE_TYPES: Final = {1, 16, 19, 20, 21, 22, 23, 24, 25, 28}  # fixed wing and VTOLs
_ROVER_TYPES: Final = {10, 11}
_SUB_TYPES: Final = {12}
_TRACKER_TYPES: Final = {5}

PX4_MAIN_MODES: Final = {
    1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
    8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION",
}  # fmt: skip
PX4_AUTO_SUB_MODES: Final = {
    1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 7: "RTGS",
    8: "FOLLOW_TARGET", 9: "PRECLAND", 10: "VTOL_TAKEOFF",
}  # fmt: skip


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` for a main mode and (for AUTO) a sub mode."""
    return (main << 16) | (sub << 24)


def ardupilot_table(mav_type: int) -> dict[int, str]:
    """ArduPilot's custom-mode table for a ``MAV_TYPE`` (Copter for multirotors and unknowns)."""
    if mav_type in _PLANE_TYPES:
        return PLANE_MODES
    if mav_type in _ROVER_TYPES:
        return ROVER_MODES
    if mav_type in _SUB_TYPES:
        return SUB_MODES
    if mav_type in _TRACKER_TYPES:
        return TRACKER_MODES
    return COPTER_MODES


def custom_mode_of(autopilot: int, mav_type: int, name: str) -> int:
    """The ``custom_mode`` number of a mode name (the inverse of :func:`mode_name`).

    Parameters
    ----------
    autopilot : int
        ``MAV_AUTOPILOT`` (ArduPilot or PX4).
    mav_type : int
        ``MAV_TYPE`` (selects the ArduPilot vehicle class).
    name : str
        Mode name as :func:`mode_name` prints it (``GUIDED``, ``AUTO.LOITER``), case-insensitive.

    Raises
    ------
    KeyError
        If the autopilot has no mode of that name.
    """
    wanted = name.strip().upper()
    if autopilot == MAV_AUTOPILOT_PX4:
        main_text, _, sub_text = wanted.partition(".")
        for main, main_name in PX4_MAIN_MODES.items():
            if main_name != main_text:
                continue
            if main != 4:
                if sub_text:
                    break
                return px4_custom_mode(main)
            for sub, sub_name in PX4_AUTO_SUB_MODES.items():
                if sub_name == sub_text:
                    return px4_custom_mode(main, sub)
        raise KeyError(f"PX4 has no mode {name!r}")
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        for number, mode in ardupilot_table(mav_type).items():
            if mode == wanted:
                return number
        raise KeyError(f"ArduPilot (MAV_TYPE {mav_type}) has no mode {name!r}")
    raise KeyError(f"no mode table for MAV_AUTOPILOT {autopilot}")


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink2.enums.get(enum, {}).get(value)
    if entry is None:
        return str(value)
    name = str(entry.name)
    return name[len(prefix) :] if name.startswith(prefix) else name


def vehicle_type_name(mav_type: int) -> str:
    """``MAV_TYPE`` without its prefix, e.g. ``QUADROTOR``."""
    return _enum_name("MAV_TYPE", mav_type, "MAV_TYPE_")


def autopilot_name(autopilot: int) -> str:
    """``MAV_AUTOPILOT`` without its prefix, e.g. ``ARDUPILOTMEGA``, ``PX4``."""
    return _enum_name("MAV_AUTOPILOT", autopilot, "MAV_AUTOPILOT_")


def system_status_name(status: int) -> str:
    """``MAV_STATE`` without its prefix, e.g. ``ACTIVE``, ``CRITICAL``."""
    return _enum_name("MAV_STATE", status, "MAV_STATE_")


def mode_name(autopilot: int, mav_type: int, base_mode: int, custom_mode: int) -> str:
    """A readable flight mode from HEARTBEAT fields.

    ArduPilot custom modes are looked up per vehicle class (copter, plane, rover, sub, tracker);
    PX4 modes are ``MAIN`` or ``AUTO.SUB``. Anything else is ``CUSTOM(<n>)`` or ``BASE(0x..)``.
    """
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"BASE(0x{base_mode:02x})"
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ardupilot_table(mav_type).get(custom_mode, f"CUSTOM({custom_mode})")
    if autopilot == MAV_AUTOPILOT_PX4:
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        main_name = PX4_MAIN_MODES.get(main)
        if main_name is None:
            return f"CUSTOM({custom_mode})"
        if main == 4:
            return f"AUTO.{PX4_AUTO_SUB_MODES.get(sub, str(sub))}"
        return main_name
    return f"CUSTOM({custom_mode})"
