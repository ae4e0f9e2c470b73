"""Arming refused during the pre-arm period, with the stack's own words (see :mod:`.readiness`).

ArduPilot answers MAV_RESULT_FAILED and sends each failing check as a CRITICAL STATUSTEXT
(``AP_Arming::check_failed``: ``"PreArm: ..."``); ``ARMING_CHECK`` = 0 or the force magic
(param2 = 2989, ArduPilot 4.0 ``GCS_MAVLINK::handle_command_component_arm_disarm``) skip the
checks; while disarmed the failing checks are repeated every 30 s (``AP_Arming::update``).
PX4 answers MAV_RESULT_TEMPORARILY_REJECTED with ``"Arming denied: Resolve system health
failures first"`` (``Commander::handle_command``), unless forced (param2 = 21196).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sitl_mock.common import M
from sitl_mock.modes import Autopilot
from sitl_mock.readiness import NEED_3D_FIX, PREARM_DISPLAY_PERIOD_S, PX4_ARMING_DENIED

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle


def checks_enabled(v: Vehicle) -> bool:
    """ArduPilot's ARMING_CHECK is not 0 (PX4: always)."""
    return v.autopilot is Autopilot.PX4 or v.params.values.get("ARMING_CHECK", 1.0) != 0.0


AP_GPS_MODES = frozenset({3, 4, 5, 6, 7, 11, 16, 17, 18, 21, 23, 24})
"""ArduCopter modes that need a position (``Mode::requires_GPS``): AUTO, GUIDED, LOITER, RTL,
CIRCLE, DRIFT, POSHOLD, BRAKE, THROW, SMART_RTL, FOLLOW, ZIGZAG. A real ArduCopter 4.0 SITL
armed in STABILIZE once the EKF had an attitude, but in GUIDED only once it used the GPS."""


def needs_position(v: Vehicle, mode: int) -> bool:
    """Arming in (or, armed, switching to) ``mode`` needs the GPS / EKF position."""
    return v.autopilot is Autopilot.PX4 or mode in AP_GPS_MODES


def ardupilot_failures(v: Vehicle) -> list[str]:
    """ArduPilot's failing pre-arm checks in the current mode (GPS ones in position modes)."""
    failures = v.readiness.prearm_failures(v.since_boot_s)
    if not needs_position(v, v.custom_mode):
        failures = [t for t in failures if t != NEED_3D_FIX]
    return failures


def arm_refusal(v: Vehicle, forced: bool) -> int | None:
    """The MAV_RESULT refusing an ARM now (after announcing why), or None: arming may go on."""
    if forced or v.readiness.ready(v.since_boot_s) or not checks_enabled(v):
        return None
    if v.autopilot is Autopilot.ARDUPILOT:
        failures = ardupilot_failures(v)
        if not failures:
            return None
        for text in failures:
            v._status_text(M.MAV_SEVERITY_CRITICAL, text)
        return int(M.MAV_RESULT_FAILED)
    v._status_text(M.MAV_SEVERITY_CRITICAL, PX4_ARMING_DENIED)
    return int(M.MAV_RESULT_TEMPORARILY_REJECTED)


def announce(v: Vehicle) -> None:
    """ArduPilot repeats its failing pre-arm checks every 30 s while disarmed (per step)."""
    if v.autopilot is not Autopilot.ARDUPILOT or v.armed:
        return
    if v._t - v.prearm_said_s < PREARM_DISPLAY_PERIOD_S - 1e-9:
        return
    v.prearm_said_s = v._t
    if checks_enabled(v):
        for text in ardupilot_failures(v):
            v._status_text(M.MAV_SEVERITY_CRITICAL, text)
