"""Is the vehicle ready to depart? Pure folding of the autopilot's own health telemetry.

:class:`ReadinessCheck` folds the messages of the autopilot (component 1) and answers
:class:`Readiness`: ``ready`` and a one-line ``reason`` naming every blocking signal, e.g.
``"GPS: no 3D fix (fix 1, 0 sats); EKF: position not ok; autopilot: PreArm: Need 3D Fix"``.

Signals and what blocks (sources in brackets):

* HEARTBEAT ``system_status``: STANDBY or ACTIVE is ready; UNINIT, BOOT, CALIBRATING (still
  starting), CRITICAL, EMERGENCY, POWEROFF, FLIGHT_TERMINATION block [MAVLink common.xml
  MAV_STATE]. No autopilot heartbeat yet blocks.
* SYS_STATUS: a sensor that matters for flight (:data:`FLIGHT_SENSORS`: gyro, accelerometer,
  magnetometer, barometer, GPS, AHRS) that is present *and* enabled but not healthy blocks
  [MAVLink SYS_STATUS, MAV_SYS_STATUS_SENSOR]. ArduPilot (4.1 and later) also reports its pre-arm
  result as ``MAV_SYS_STATUS_PREARM_CHECK``: present and not healthy blocks; MAVSDK reads
  ``armable`` from that bit the same way [MAVSDK telemetry_impl.cpp, sys_status].
* GPS_RAW_INT ``fix_type`` below ``GPS_FIX_TYPE_3D_FIX`` (3) blocks [MAVLink GPS_FIX_TYPE;
  ArduPilot "PreArm: Need 3D Fix" in AP_Arming / Copter pre-arm checks].
* EKF_STATUS_REPORT (ArduPilot only): the flags must hold ``EKF_ATTITUDE``,
  ``EKF_VELOCITY_HORIZ`` and ``EKF_POS_HORIZ_ABS``, and neither ``EKF_CONST_POS_MODE`` nor
  ``EKF_UNINITIALIZED`` [ardupilotmega.xml EKF_STATUS_FLAGS; ArduPilot docs "EKF failsafe" and
  "PreArm: EKF attitude is bad"].
* EXTENDED_SYS_STATE ``landed_state``: ``MAV_LANDED_STATE_UNDEFINED`` blocks (the departure
  needs to know the drone is on the ground) [MAVLink EXTENDED_SYS_STATE].
* STATUSTEXT: the latest ``PreArm: ...``, ``Arm: ...``, ``Arming denied ...`` or ``Preflight
  Fail ...`` text is kept with its time (:attr:`Readiness.autopilot_text`) and appended to the
  reason while something blocks. A text alone does not block: ArduPilot repeats its pre-arm
  failure every 30 s whether or not it still holds, so a kept text cannot tell when it stopped
  being true; the measurable signals above (and the PREARM_CHECK bit) decide.

Signals a vehicle never sends do not block: each of SYS_STATUS, GPS_RAW_INT, EXTENDED_SYS_STATE
and (ArduPilot) EKF_STATUS_REPORT blocks as "waiting for ..." until it arrives, or until it is
known not to come: the vehicle refused to stream it, or it did not come after the companion's
last re-request (:mod:`companion.app.telemetry_watch`; the core puts those message ids in
:attr:`ReadinessCheck.not_sent`), or, as a backstop, ``absent_after_s`` (monotonic) after the
first autopilot heartbeat. PX4 is not asked for EKF_STATUS_REPORT (it has none). Once seen, a
signal is judged by its latest value. A sensor bit that is not "present" *and* "enabled" does
not block either (ArduCopter 4.0 reports its XY/Z position controllers present, not enabled and
not healthy in STABILIZE; it never sets the PREARM_CHECK bit).

Times are the caller's monotonic seconds; nothing here reads a clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2

__all__ = [
    "ABSENT_AFTER_S",
    "FLIGHT_SENSORS",
    "Readiness",
    "ReadinessCheck",
    "is_refusal_text",
    "readiness_requests",
]

M = mavlink2

ABSENT_AFTER_S: Final = 10.0
"""Monotonic seconds after the first heartbeat a signal not seen yet is taken as not sent."""

FLIGHT_SENSORS: Final[dict[int, str]] = {
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO: "gyro",
    M.MAV_SYS_STATUS_SENSOR_3D_ACCEL: "accelerometer",
    M.MAV_SYS_STATUS_SENSOR_3D_MAG: "compass",
    M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: "barometer",
    M.MAV_SYS_STATUS_SENSOR_GPS: "GPS",
    M.MAV_SYS_STATUS_AHRS: "AHRS",
}
"""The SYS_STATUS sensors whose ill health blocks a departure, with their names."""

PREARM_BIT: Final = int(M.MAV_SYS_STATUS_PREARM_CHECK)

EKF_NEEDED: Final[dict[int, str]] = {
    M.EKF_ATTITUDE: "attitude",
    M.EKF_VELOCITY_HORIZ: "velocity",
    M.EKF_POS_HORIZ_ABS: "position",
}
"""EKF_STATUS_FLAGS that must be set, with the words the reason uses."""

_OK_STATES: Final = {M.MAV_STATE_STANDBY, M.MAV_STATE_ACTIVE}
_STATE_WORDS: Final[dict[int, str]] = {
    M.MAV_STATE_UNINIT: "not initialised",
    M.MAV_STATE_BOOT: "booting",
    M.MAV_STATE_CALIBRATING: "calibrating",
    M.MAV_STATE_CRITICAL: "critical",
    M.MAV_STATE_EMERGENCY: "emergency",
    M.MAV_STATE_POWEROFF: "powering off",
    M.MAV_STATE_FLIGHT_TERMINATION: "flight termination",
}
_REFUSAL_PREFIXES: Final = ("prearm:", "arm:", "arming denied", "preflight fail")


def is_refusal_text(text: str) -> bool:
    """Whether an autopilot STATUSTEXT says why it will not arm (ArduPilot ``PreArm: ...``,
    ``Arm: ...``; PX4 ``Arming denied ...``, ``Preflight Fail: ...``)."""
    return text.strip().lower().startswith(_REFUSAL_PREFIXES)


def readiness_requests(autopilot: int, rate_hz: float) -> tuple[tuple[int, float], ...]:
    """The autopilot-specific telemetry readiness needs beyond
    :func:`companion.app.vehicle.telemetry_requests`, as ``(message id, Hz)``: ArduPilot's
    EKF_STATUS_REPORT (PX4 has no such message)."""
    if autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ((M.MAVLINK_MSG_ID_EKF_STATUS_REPORT, rate_hz),)
    return ()


@dataclass(frozen=True)
class Readiness:
    """The vehicle's readiness now.

    Attributes
    ----------
    ready : bool
        Nothing blocks.
    reason : str
        One line naming what blocks (``""`` when ready).
    autopilot_text : str
        The latest refusal STATUSTEXT of the autopilot (``""``: none seen).
    autopilot_text_s : float | None
        When it arrived (monotonic s).
    """

    ready: bool
    reason: str
    autopilot_text: str = ""
    autopilot_text_s: float | None = None


class ReadinessCheck:
    """Folds the autopilot's messages into :class:`Readiness` (see the module notes).

    Parameters
    ----------
    absent_after_s : float
        Grace after the first heartbeat for a signal to show up before it is taken as not sent.
    """

    def __init__(self, absent_after_s: float = ABSENT_AFTER_S) -> None:
        self.absent_after_s = absent_after_s
        self.first_heartbeat_s: float | None = None
        self.autopilot: int | None = None
        self.system_status: int | None = None
        self.sensors: decode.SysStatus | None = None
        self.gps: decode.GpsRaw | None = None
        self.ekf_flags: int | None = None
        self.landed_state: int | None = None
        self.text = ""
        self.text_s: float | None = None
        self.not_sent: set[int] = set()
        """Message ids known not to come (refused, or given up after re-requests)."""

    def on_message(self, m: Any, now_s: float) -> bool:
        """Fold one message of the autopilot in (the caller passes component 1 only); returns
        whether it was used. Malformed values are ignored, never raised."""
        t = m.get_type()
        try:
            if t == "HEARTBEAT":
                if m.autopilot == M.MAV_AUTOPILOT_INVALID or m.type == M.MAV_TYPE_GCS:
                    return False
                if self.first_heartbeat_s is None:
                    self.first_heartbeat_s = now_s
                self.autopilot = int(m.autopilot)
                self.system_status = int(m.system_status)
            elif t == "SYS_STATUS":
                self.sensors = decode.sys_status(m)
            elif t == "GPS_RAW_INT":
                self.gps = decode.gps_raw(m)
            elif t == "EKF_STATUS_REPORT":
                self.ekf_flags = int(m.flags)
            elif t == "EXTENDED_SYS_STATE":
                self.landed_state = int(m.landed_state)
            elif t == "STATUSTEXT":
                raw = m.text
                text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
                text = text.rstrip("\x00").strip()
                if not is_refusal_text(text):
                    return False
                self.text, self.text_s = text, now_s
            else:
                return False
        except (AttributeError, TypeError, ValueError):
            return False
        return True

    def _waiting(self, now_s: float, msg_id: int) -> bool:
        """A signal not seen yet may still come."""
        first = self.first_heartbeat_s
        if msg_id in self.not_sent or first is None:
            return False
        return now_s - first < self.absent_after_s

    def blockers(self, now_s: float) -> list[str]:
        """What blocks now, one short phrase each (empty: ready)."""
        if self.first_heartbeat_s is None or self.system_status is None:
            return ["no heartbeat from the autopilot"]
        out: list[str] = []
        if self.system_status not in _OK_STATES:
            word = _STATE_WORDS.get(self.system_status, f"state {self.system_status}")
            out.append(f"autopilot: {word}")
        s = self.sensors
        if s is None:
            if self._waiting(now_s, M.MAVLINK_MSG_ID_SYS_STATUS):
                out.append("waiting for SYS_STATUS")
        else:
            bad = s.unhealthy_sensors
            names = [name for bit, name in FLIGHT_SENSORS.items() if bad & bit]
            if names:
                out.append(f"sensors unhealthy: {', '.join(names)}")
            if bad & PREARM_BIT:
                out.append("autopilot: pre-arm checks failing")
        g = self.gps
        if g is None:
            if self._waiting(now_s, M.MAVLINK_MSG_ID_GPS_RAW_INT):
                out.append("waiting for GPS_RAW_INT")
        elif g.fix_type < M.GPS_FIX_TYPE_3D_FIX:
            sats = "?" if g.satellites is None else str(g.satellites)
            out.append(f"GPS: no 3D fix (fix {g.fix_type}, {sats} sats)")
        if self.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA:
            f = self.ekf_flags
            if f is None:
                if self._waiting(now_s, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT):
                    out.append("waiting for EKF_STATUS_REPORT")
            else:
                out.extend(_ekf_blockers(f))
        if self.landed_state is None:
            if self._waiting(now_s, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
                out.append("waiting for EXTENDED_SYS_STATE")
        elif self.landed_state == M.MAV_LANDED_STATE_UNDEFINED:
            out.append("landed state unknown")
        return out

    def check(self, now_s: float) -> Readiness:
        """Readiness at monotonic time ``now_s``."""
        out = self.blockers(now_s)
        if out and self.text:
            out.append(f"autopilot: {self.text}")
        return Readiness(not out, "; ".join(out), self.text, self.text_s)


def _ekf_blockers(flags: int) -> list[str]:
    if flags == 0 or flags & M.EKF_UNINITIALIZED:
        return ["EKF: not initialised"]
    out = []
    missing = [word for bit, word in EKF_NEEDED.items() if not flags & bit]
    if missing:
        out.append(f"EKF: {', '.join(missing)} not ok")
    if flags & M.EKF_CONST_POS_MODE:
        out.append("EKF: constant position mode")
    return out
