"""A readable timeline of what an autopilot says: changes only, on two clocks (pure).

:class:`Timeline` takes decoded pymavlink messages with the wall time and returns one line per
*change*: HEARTBEAT mode/armed/system_status, GPS_RAW_INT fix and satellites,
EKF_STATUS_REPORT flags, SYS_STATUS enabled-but-unhealthy sensors and the PREARM_CHECK bit,
EXTENDED_SYS_STATE landed state, every STATUSTEXT and COMMAND_ACK. ``python -m
tools.sitl_probe`` prints it; docs/real_sitl.md quotes it.

Examples
--------
>>> from companion.mavlink.dialect import mavlink2 as M
>>> mav = M.MAVLink(None, 1, 1)
>>> tl = Timeline()
>>> hb = mav.heartbeat_encode(2, 3, 0x51, 0, 3)
>>> tl.on(hb, 0.5), tl.on(hb, 0.7)
(['HEARTBEAT STABILIZE disarmed STANDBY'], [])
>>> tl.on(mav.statustext_encode(2, b"PreArm: Need 3D Fix"), 1.0)
["STATUSTEXT sev 2 'PreArm: Need 3D Fix'"]
"""

from __future__ import annotations

from typing import Any, Final

from companion.mavlink.dialect import mavlink2
from companion.mavlink.modes import COPTER_MODES

__all__ = ["PREARM_CHECK", "Timeline", "ekf_flag_names", "result_name", "sensor_names"]

M = mavlink2
PREARM_CHECK: Final = 0x10000000
"""MAV_SYS_STATUS_PREARM_CHECK (common.xml): set in SYS_STATUS when pre-arm checks pass."""


def _names(enum: str, bits: int, prefix: str) -> list[str]:
    table = M.enums[enum]
    out = []
    for value in sorted(v for v in table if isinstance(v, int) and v > 0 and v & (v - 1) == 0):
        if bits & value:
            out.append(table[value].name.removeprefix(prefix))
    return out


def sensor_names(bits: int) -> list[str]:
    """MAV_SYS_STATUS_SENSOR names of the set bits.

    >>> sensor_names(0x10000000 | 0x20)
    ['SENSOR_GPS', 'PREARM_CHECK']
    """
    return _names("MAV_SYS_STATUS_SENSOR", bits, "MAV_SYS_STATUS_")


def ekf_flag_names(flags: int) -> list[str]:
    """EKF_STATUS_FLAGS names of the set bits (ardupilotmega.xml).

    >>> ekf_flag_names(0x11)
    ['ATTITUDE', 'POS_HORIZ_ABS']
    """
    return _names("EKF_STATUS_FLAGS", flags, "EKF_")


def result_name(result: int) -> str:
    """MAV_RESULT name without its prefix (``ACCEPTED``, ``FAILED``...).

    >>> result_name(3)
    'UNSUPPORTED'
    """
    entry = M.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


class Timeline:
    """Changes in what the autopilot reports (see the module docstring)."""

    def __init__(self) -> None:
        self._last: dict[str, Any] = {}
        self.boot_s: float | None = None
        """The vehicle clock (``time_boot_ms``) of the latest message that carries it."""

    def _changed(self, key: str, value: Any) -> bool:
        if self._last.get(key) == value:
            return False
        self._last[key] = value
        return True

    def on(self, msg: Any, wall_s: float) -> list[str]:
        """The timeline lines ``msg`` adds (none when nothing changed)."""
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.boot_s = msg.time_boot_ms / 1000.0
        if kind == "HEARTBEAT" and msg.autopilot != M.MAV_AUTOPILOT_INVALID:
            armed = "armed" if msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED else "disarmed"
            status = M.enums["MAV_STATE"][msg.system_status].name.removeprefix("MAV_STATE_")
            mode = COPTER_MODES.get(msg.custom_mode, str(msg.custom_mode))
            text = f"HEARTBEAT {mode} {armed} {status}"
            return [text] if self._changed("hb", text) else []
        if kind == "GPS_RAW_INT":
            text = f"GPS_RAW_INT fix_type {msg.fix_type} satellites {msg.satellites_visible}"
            return [text] if self._changed("gps", text) else []
        if kind == "EKF_STATUS_REPORT":
            text = f"EKF_STATUS_REPORT flags 0x{msg.flags:x} {'|'.join(ekf_flag_names(msg.flags))}"
            return [text] if self._changed("ekf", msg.flags) else []
        if kind == "SYS_STATUS":
            present = msg.onboard_control_sensors_present
            enabled = msg.onboard_control_sensors_enabled
            health = msg.onboard_control_sensors_health
            bad = sensor_names(enabled & ~health)
            text = (
                f"SYS_STATUS present 0x{present:x} enabled 0x{enabled:x} health 0x{health:x}; "
                f"enabled-but-unhealthy: {','.join(bad) or 'none'}; "
                f"PREARM_CHECK present={bool(present & PREARM_CHECK)} "
                f"healthy={bool(health & PREARM_CHECK)}"
            )
            return [text] if self._changed("sys", (present, enabled, health)) else []
        if kind == "EXTENDED_SYS_STATE":
            name = M.enums["MAV_LANDED_STATE"][msg.landed_state].name
            text = f"EXTENDED_SYS_STATE {name.removeprefix('MAV_LANDED_STATE_')}"
            return [text] if self._changed("ess", text) else []
        if kind == "STATUSTEXT":
            return [f"STATUSTEXT sev {msg.severity} {msg.text!r}"]
        if kind == "COMMAND_ACK":
            name = M.enums["MAV_CMD"].get(msg.command)
            cmd = name.name.removeprefix("MAV_CMD_") if name is not None else str(msg.command)
            return [f"COMMAND_ACK {cmd} {result_name(msg.result)}"]
        return []
