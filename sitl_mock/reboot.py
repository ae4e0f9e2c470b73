"""A restart of the simulated autopilot: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246) or a brown-out.

After a reboot the autopilot starts again from nothing: ``time_boot_ms`` counts from 0, it is
disarmed in its initial mode, the pre-arm period runs again (no GPS fix, EKF not converged),
telemetry streams are back to their defaults (SET_MESSAGE_INTERVAL requests are forgotten, as
a real ArduCopter 4.0 SITL forgot them), a running mission stops (the stored mission and the
parameters survive, they are in EEPROM / flash). The airframe stays where it is: on the
ground it is still on its pad; in the air the motors stop, which is a hard failure (the mock's
emergency descent, then stopped on the ground; real hardware would fall).

ArduPilot (``GCS_MAVLINK::handle_preflight_reboot``): refused with MAV_RESULT_FAILED while
armed (no force option), param1 other than 1 (reboot) or 3 (reboot to bootloader) is
UNSUPPORTED, else ACCEPTED is sent before rebooting; it announces "Initialising APM".
PX4 (``Commander::handle_command``): DENIED while armed, param1 = 1 reboots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sitl_mock import flight
from sitl_mock.common import M, finite
from sitl_mock.modes import INITIAL_MODE, Autopilot, Behaviour, behaviour_of
from sitl_mock.telemetry import Streams, default_intervals

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

INITIALISING = "Initialising APM"


def refusal(v: Vehicle, param1: float) -> int | None:
    """The MAV_RESULT refusing a reboot command now, or None: reboot."""
    ardupilot = v.autopilot is Autopilot.ARDUPILOT
    if v.armed:
        return int(M.MAV_RESULT_FAILED if ardupilot else M.MAV_RESULT_DENIED)
    allowed = (1, 3) if ardupilot else (1,)
    if not finite(param1) or param1 not in allowed:
        return int(M.MAV_RESULT_UNSUPPORTED)
    return None


def reboot(v: Vehicle) -> None:
    """Restart the simulated autopilot at the vehicle's current time."""
    if v.in_air and not v.hard_failed:
        flight.hard_failure(v, "autopilot rebooted in flight")
    if v.autopilot is Autopilot.ARDUPILOT:
        v._status_text(M.MAV_SEVERITY_INFO, INITIALISING)
    t = v._t
    v.armed = False
    v.booted_at_s = t
    v.prearm_said_s = t
    v.reboots += 1
    v.custom_mode = INITIAL_MODE[v.autopilot]
    if not v.in_air:
        v.behaviour = behaviour_of(v.autopilot, v.custom_mode) or Behaviour.HOLD
    v.streams = Streams(t, default_intervals(v.autopilot))
    mi = v.mission
    mi.running = False
    mi.current = 0
    mi.upload_deadline_s = None
    mi.auto_takeoff = False
    v._last_cmd.clear()
    v.landed_at_s = None
    v.armed_at_s = None
    v.pm.set_speed(v.params.cruise_m_s())
    v._apply_rate_params()
