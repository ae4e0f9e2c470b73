"""The conformance table: one row per real-autopilot behaviour the mock imitates and the
companion's flight flow relies on, each naming the document it comes from.

A test covers a row with ``@covers("ROW_ID", "mock")`` (what :mod:`sitl_mock` does) or
``@covers("ROW_ID", "companion")`` (what the companion's flow does); ``test_table_complete``
checks that every row is covered on each side it names. A row whose ``companion`` is a text
instead of ``True`` says why the companion has no flow for it (it is asserted on the mock only).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, TypeVar

Side = Literal["mock", "companion"]
F = TypeVar("F", bound=Callable[..., object])


@dataclass(frozen=True)
class Row:
    """One documented behaviour."""

    behaviour: str
    source: str
    companion: bool | str = True
    """True: the companion's flow is asserted too; a text: why it is not."""


AP_DOC = "ArduPilot Copter docs"
PX4_DOC = "PX4 User Guide / PX4 source"
SPEC = "MAVLink common.xml"

ROWS: dict[str, Row] = {
    "AP_TAKEOFF_GUIDED_ONLY": Row(
        "ArduCopter refuses MAV_CMD_NAV_TAKEOFF outside GUIDED (FAILED); the companion sends "
        "DO_SET_MODE GUIDED (custom mode 4) before NAV_TAKEOFF",
        f"{AP_DOC}: Copter Commands in Guided Mode (takeoff); MAVSDK ActionImpl::takeoff on "
        "ArduPilot (DO_SET_MODE GUIDED first)",
    ),
    "AP_ZERO_UNUSED_PARAMS": Row(
        "ArduPilot COMMAND_LONG params it does not define must be 0, not NaN (the mock answers "
        "NaN with DENIED and counts a protocol error); the companion sends 0",
        "ArduPilot issue: NaN in NAV_TAKEOFF params crashed SITL (FPE); MAVSDK MavlinkCommandSender"
        " sends 0 for unused params to ArduPilot",
    ),
    "AP_REPOSITION_FALLBACK": Row(
        "Older ArduCopter answers COMMAND_INT DO_REPOSITION with UNSUPPORTED; the companion falls "
        "back to SET_POSITION_TARGET_GLOBAL_INT (position-only type mask) in GUIDED and remembers",
        f"{AP_DOC}: Copter Commands in Guided Mode (SET_POSITION_TARGET_GLOBAL_INT); ArduCopter "
        "4.0 GCS_Mavlink handle_command_int_packet",
    ),
    "AP_CHANGE_SPEED": Row(
        "DO_CHANGE_SPEED p1 = 1 (ground speed), p2 m/s, p3 -1 changes the GUIDED speed",
        f"{SPEC} MAV_CMD_DO_CHANGE_SPEED; {AP_DOC}: Copter Commands in Guided Mode",
    ),
    "AP_LAND": Row(
        "NAV_LAND (or DO_SET_MODE LAND, custom mode 9) lands where the copter is",
        f"{AP_DOC}: MAV_CMD_NAV_LAND; Copter flight modes (LAND = 9)",
    ),
    "PX4_TAKEOFF": Row(
        "PX4 flies NAV_TAKEOFF in Takeoff mode (AUTO.TAKEOFF), then holds",
        f"{PX4_DOC}: Takeoff mode; MAVSDK ActionImpl::takeoff",
    ),
    "PX4_REPOSITION_HOLD": Row(
        "PX4 flies DO_REPOSITION in Hold mode (AUTO.LOITER)",
        f"{PX4_DOC}: Hold mode (DO_REPOSITION); MAVSDK ActionImpl::goto_location",
    ),
    "PX4_LAND": Row(
        "PX4 flies NAV_LAND in Land mode (AUTO.LAND)",
        f"{PX4_DOC}: Land mode",
    ),
    "PX4_MODE_ENCODING": Row(
        "PX4 custom_mode = main_mode << 16 | sub_mode << 24; DO_SET_MODE p2 main, p3 sub",
        f"{PX4_DOC}: px4_custom_mode.h",
    ),
    "PREARM_NEED_3D_FIX": Row(
        "For the first seconds after boot ARM is refused with STATUSTEXT 'PreArm: Need 3D Fix' "
        "and GPS_RAW_INT reports fix_type < 3; the companion waits for readiness, retries ARM "
        "with back-off and surfaces the autopilot's text",
        f"{AP_DOC}: Pre-Arm Safety Checks; {SPEC} GPS_FIX_TYPE",
    ),
    "AP_EKF_STATUS": Row(
        "ArduPilot sends EKF_STATUS_REPORT; its flags are not good until the EKF has converged; "
        "the companion's readiness needs attitude, horizontal position and velocity flags",
        "ArduPilot dialect ardupilotmega.xml EKF_STATUS_REPORT / EKF_STATUS_FLAGS",
    ),
    "SYS_STATUS_HEALTH": Row(
        "SYS_STATUS onboard_control_sensors_present/enabled/health: a present, enabled, "
        "unhealthy sensor (GPS, AHRS) blocks readiness",
        f"{SPEC} SYS_STATUS, MAV_SYS_STATUS_SENSOR",
    ),
    "LANDED_STATE": Row(
        "EXTENDED_SYS_STATE.landed_state says on ground / in air",
        f"{SPEC} EXTENDED_SYS_STATE, MAV_LANDED_STATE",
    ),
    "FLOW_FROM_HEARTBEAT": Row(
        "The flight flow follows HEARTBEAT.autopilot (3 ArduPilot, 12 PX4), refined by "
        "AUTOPILOT_VERSION capabilities",
        f"{SPEC} HEARTBEAT, MAV_AUTOPILOT, AUTOPILOT_VERSION, MAV_PROTOCOL_CAPABILITY",
    ),
    "AP_MISSION_ITEM0_HOME": Row(
        "ArduPilot overwrites mission item 0 with home; it is never flown as a waypoint",
        f"{AP_DOC} (dev): Mission Protocol, 'ArduPilot uses the first item as home'",
        companion="the companion flies legs by GUIDED setpoints, not missions",
    ),
    "AP_AUTO_NEEDS_TAKEOFF": Row(
        "ArduCopter refuses AUTO / MISSION_START on the ground without a takeoff item "
        "('Auto: Missing Takeoff Cmd'); PX4 takes off by itself",
        f"{AP_DOC}: Auto mode; {PX4_DOC}: Mission mode",
        companion="the companion flies legs by GUIDED setpoints, not missions",
    ),
    "TYPED_PARAMS": Row(
        "Parameters carry their stack's real names and types (SYSID_THISMAV INT16, ARMING_CHECK, "
        "FENCE_*, BATT_*, WPNAV_*, RTL_ALT; MAV_SYS_ID INT32, MPC_*, NAV_*, COM_*)",
        f"{AP_DOC}: Complete Parameter List; {PX4_DOC}: Parameter Reference; {SPEC} PARAM_VALUE",
        companion="the companion reads no parameters",
    ),
    "REBOOT": Row(
        "MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246) p1 = 1 restarts the autopilot: time_boot_ms "
        "starts again from 0; the companion detects the reboot and re-plans or stops with a reason",
        f"{SPEC} MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN",
    ),
    "ACK_TO_SENDER": Row(
        "COMMAND_ACK goes only to the link the command came from",
        f"{SPEC} Command Protocol; ArduPilot GCS_MAVLINK (ACK on the receiving channel)",
        companion="the companion's sender matches ACKs by command id from its vehicle only",
    ),
}


COVERED: set[tuple[str, Side]] = set()


def covers(row_id: str, side: Side) -> Callable[[F], F]:
    """Mark a test as covering ``row_id`` on ``side`` (unknown rows fail at import)."""
    if row_id not in ROWS:
        raise KeyError(f"no conformance row {row_id!r}")
    COVERED.add((row_id, side))

    def mark(fn: F) -> F:
        return fn

    return mark
