"""What a real autopilot reports while it boots: no GPS fix, an unconverged EKF, refused arming.

A pure function of the time since the (simulated) autopilot booted and its pre-arm period
``prearm_s``. Before ``attitude_s`` (2 s, or the whole period if it is shorter) the EKF has no
attitude; until ``prearm_s`` the GPS has no fix; from ``prearm_s`` on, everything is good.

Sources
-------
* ArduPilot ``AP_Arming::gps_checks`` -> ``"PreArm: Need 3D Fix"`` and
  ``AP_Arming_Copter`` -> ``"PreArm: EKF attitude is bad"``, both ``MAV_SEVERITY_CRITICAL``;
  an ARM command failing its checks is answered ``MAV_RESULT_FAILED``
  (``GCS_MAVLINK::handle_command_component_arm_disarm``); while disarmed the failing checks
  are repeated every ``PREARM_DISPLAY_PERIOD`` = 30 s (``AP_Arming::update``).
  ``ARMING_CHECK`` = 0 skips the checks (Copter docs, "Pre-Arm Safety Checks").
* PX4 ``Commander::handle_command`` answers a denied arming transition with
  ``VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED`` and logs
  ``"Arming denied: Resolve system health failures first"`` (critical).
* EKF_STATUS_REPORT flags (ardupilotmega.xml ``EKF_STATUS_FLAGS``): a converged EKF3 with GPS
  reports 831 (attitude, horizontal and vertical velocity, relative and absolute horizontal
  position, absolute vertical position, predicted horizontal positions); without GPS it runs
  in constant-position mode with attitude and the baro's vertical estimates only.
* GPS_RAW_INT: ``fix_type`` GPS_FIX_TYPE_NO_FIX (1) with 0 satellites and unknown accuracy
  (UINT16_MAX) before the fix, then GPS_FIX_TYPE_3D_FIX with about 10 satellites.

Examples
--------
>>> r = Readiness(prearm_s=10.0)
>>> r.gps(1.0), r.gps(10.0)
((1, 0), (3, 10))
>>> r.ekf_flags(0.5), r.ekf_flags(3.0), r.ekf_flags(10.0)
(0, 165, 831)
>>> Readiness(prearm_s=0.0).ready(0.0)
True
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_mock.common import M

ATTITUDE_S = 2.0
"""Simulated seconds after boot until the EKF has an attitude (when the period is longer)."""
PREARM_DISPLAY_PERIOD_S = 30.0
"""ArduPilot repeats its failing pre-arm checks this often while disarmed."""

EKF_GOOD = (
    M.EKF_ATTITUDE
    | M.EKF_VELOCITY_HORIZ
    | M.EKF_VELOCITY_VERT
    | M.EKF_POS_HORIZ_REL
    | M.EKF_POS_HORIZ_ABS
    | M.EKF_POS_VERT_ABS
    | M.EKF_PRED_POS_HORIZ_REL
    | M.EKF_PRED_POS_HORIZ_ABS
)
"""831: what a converged ArduPilot EKF3 with a 3D fix reports."""
EKF_NO_GPS = M.EKF_ATTITUDE | M.EKF_VELOCITY_VERT | M.EKF_POS_VERT_ABS | M.EKF_CONST_POS_MODE
"""165: attitude and baro height, constant-position mode (no GPS yet)."""

NEED_3D_FIX = "PreArm: Need 3D Fix"
EKF_ATTITUDE_BAD = "PreArm: EKF attitude is bad"
PX4_ARMING_DENIED = "Arming denied: Resolve system health failures first"
GPS_SATELLITES = 10


@dataclass(frozen=True)
class Readiness:
    """The boot timeline of one simulated autopilot."""

    prearm_s: float
    """Simulated seconds from boot until the pre-arm checks pass (0: at once)."""

    @property
    def attitude_s(self) -> float:
        """When the EKF has an attitude."""
        return min(ATTITUDE_S, self.prearm_s)

    def attitude_ok(self, since_boot_s: float) -> bool:
        """The EKF has an attitude (AHRS healthy)."""
        return since_boot_s >= self.attitude_s

    def ready(self, since_boot_s: float) -> bool:
        """GPS 3D fix, EKF converged, pre-arm checks pass."""
        return since_boot_s >= self.prearm_s

    def gps(self, since_boot_s: float) -> tuple[int, int]:
        """GPS_RAW_INT ``fix_type`` and ``satellites_visible``."""
        if self.ready(since_boot_s):
            return M.GPS_FIX_TYPE_3D_FIX, GPS_SATELLITES
        return M.GPS_FIX_TYPE_NO_FIX, 0

    def ekf_flags(self, since_boot_s: float) -> int:
        """EKF_STATUS_REPORT ``flags``."""
        if self.ready(since_boot_s):
            return int(EKF_GOOD)
        return int(EKF_NO_GPS) if self.attitude_ok(since_boot_s) else 0

    def prearm_failures(self, since_boot_s: float) -> list[str]:
        """ArduPilot's failing pre-arm checks, as it words them (empty: ready)."""
        if self.ready(since_boot_s):
            return []
        texts = [] if self.attitude_ok(since_boot_s) else [EKF_ATTITUDE_BAD]
        return [*texts, NEED_3D_FIX]
