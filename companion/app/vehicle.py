"""What the companion knows about its vehicle, from its telemetry (pure), and the online
soft-failure confirmation from energy.

:class:`VehicleView` folds MAVLink messages into the latest armed state, position, speeds,
battery and landed state; times are *vehicle* seconds (``time_boot_ms``), which follow the
vehicle's (possibly sped-up) clock, kept continuous across a reboot of the autopilot by
:class:`~companion.app.reboot.BootClock` (the reboots detected wait in ``VehicleView.changes``).

:class:`EnergyWatch` is the paper's online confirmation: while the drone cruises (level, at its
commanded speed), its measured battery power ``ec`` (SYS_STATUS voltage × current) is compared
with ``ex``, the energy model's power for its speed and payload
(:func:`companion.core.energy.power_w`). ``ec >= ex·(1 + ε)`` on ``confirm_samples``
consecutive samples confirms a soft failure now, whatever was predicted; the onset is the first
sample of that run and the multiplier the median ratio of the run. A confirmation is latched
(soft failures persist).
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Any

from companion.app.reboot import BootClock, VehicleChange
from companion.core.energy import DroneProfile, power_w
from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2

M = mavlink2


class VehicleView:
    """Latest vehicle state from its messages (only component 1, the autopilot)."""

    def __init__(self) -> None:
        self.vehicle_s: float | None = None
        self.armed = False
        self.emergency = False
        self.lat_deg: float | None = None
        self.lon_deg: float | None = None
        self.rel_alt_m = 0.0
        self.groundspeed_m_s = 0.0
        self.climb_m_s = 0.0
        self.battery_pct: float | None = None
        self.charging = False
        self.power_w: float | None = None
        self.landed_state = M.MAV_LANDED_STATE_UNDEFINED
        self.heartbeats = 0
        self.messages = 0
        self.clock = BootClock()
        self.changes: list[VehicleChange] = []
        """Reboots detected from ``time_boot_ms``, for the core to take."""

    @property
    def on_ground(self) -> bool:
        """Landed (EXTENDED_SYS_STATE, else low and slow)."""
        if self.landed_state != M.MAV_LANDED_STATE_UNDEFINED:
            return bool(self.landed_state == M.MAV_LANDED_STATE_ON_GROUND)
        return self.rel_alt_m < 0.3 and self.groundspeed_m_s < 0.3

    @property
    def has_position(self) -> bool:
        """A GLOBAL_POSITION_INT has arrived."""
        return self.lat_deg is not None and self.vehicle_s is not None

    def _boot(self, m: Any, mono_s: float | None) -> None:
        t = getattr(m, "time_boot_ms", None)
        if isinstance(t, int) and t > 0:
            change = self.clock.on_boot_ms(t, mono_s)
            if change is not None:
                self.changes.append(change)
            self.vehicle_s = self.clock.vehicle_s

    def on_message(self, m: Any, compid: int, mono_s: float | None = None) -> str | None:
        """Fold one message in (received at monotonic ``mono_s``, which lets the clock count
        a reboot's outage: :class:`~companion.app.reboot.BootClock`); returns its type if
        used."""
        if compid != 1:
            return None
        t = m.get_type()
        self.messages += 1
        if t == "HEARTBEAT":
            if m.type == M.MAV_TYPE_GCS or m.autopilot == M.MAV_AUTOPILOT_INVALID:
                return None
            hb = decode.heartbeat(m)
            self.heartbeats += 1
            self.armed = hb.armed
            self.emergency = hb.system_status == M.MAV_STATE_EMERGENCY
        elif t == "GLOBAL_POSITION_INT":
            self._boot(m, mono_s)
            pos = decode.global_position(m)
            self.lat_deg = pos.lat_deg
            self.lon_deg = pos.lon_deg
            self.rel_alt_m = pos.relative_alt_m
        elif t == "VFR_HUD":
            hud = decode.vfr_hud(m)
            self.groundspeed_m_s = hud.groundspeed_m_s
            self.climb_m_s = hud.climb_m_s
        elif t == "SYS_STATUS":
            b = decode.sys_status(m).battery
            if b.power_w is not None:
                self.power_w = b.power_w
            if b.remaining_pct is not None:
                self.battery_pct = b.remaining_pct
        elif t == "BATTERY_STATUS":
            bs = decode.battery_status(m)
            if bs.battery.remaining_pct is not None:
                self.battery_pct = bs.battery.remaining_pct
            self.charging = bs.charge_state == M.MAV_BATTERY_CHARGE_STATE_CHARGING
        elif t == "EXTENDED_SYS_STATE":
            self.landed_state = decode.extended_sys_state(m).landed_state
        elif t in ("ATTITUDE", "HIGHRES_IMU", "SYSTEM_TIME", "NAV_CONTROLLER_OUTPUT"):
            self._boot(m, mono_s)
        else:
            return None
        return str(t)


@dataclass(frozen=True)
class Confirmation:
    """A soft failure confirmed from energy: onset (vehicle s) and consumption multiplier."""

    onset_vehicle_s: float
    multiplier: float
    samples: int


class EnergyWatch:
    """Online soft-failure confirmation ``ec >= ex + ε`` (see the module docstring).

    Parameters
    ----------
    profile, payload_kg
        The energy model and this drone's payload.
    epsilon : float
        Relative margin ε: confirmation needs ``ec / ex >= 1 + ε``.
    confirm_samples : int
        Consecutive samples needed.
    """

    def __init__(
        self,
        profile: DroneProfile,
        payload_kg: float,
        epsilon: float = 0.2,
        confirm_samples: int = 4,
    ) -> None:
        self.profile = profile
        self.payload_kg = payload_kg
        self.epsilon = epsilon
        self.confirm_samples = confirm_samples
        self.confirmed: Confirmation | None = None
        self._run: list[tuple[float, float]] = []
        self.samples = 0
        self.last_ratio: float | None = None

    def sample(
        self, vehicle_s: float, power_w_meas: float, speed_m_s: float, commanded_m_s: float | None
    ) -> Confirmation | None:
        """One cruise sample; returns the confirmation when it happens (once)."""
        if self.confirmed is not None or commanded_m_s is None:
            return None
        if speed_m_s < 5.0 or abs(speed_m_s - commanded_m_s) > 1.5 or power_w_meas <= 0.0:
            return None
        ex = power_w(self.profile, speed_m_s, self.payload_kg)
        ratio = power_w_meas / ex
        self.samples += 1
        self.last_ratio = ratio
        if ratio >= 1.0 + self.epsilon:
            self._run.append((vehicle_s, ratio))
        else:
            self._run.clear()
        if len(self._run) >= self.confirm_samples:
            k = statistics.median(r for _, r in self._run)
            self.confirmed = Confirmation(self._run[0][0], max(1.0, k), len(self._run))
            return self.confirmed
        return None


def telemetry_requests(rate_hz: float) -> tuple[tuple[int, float], ...]:
    """(message id, rate in Hz) the companion asks its vehicle for with SET_MESSAGE_INTERVAL
    (also used by :mod:`sitl_mock.offline` to fly earlier flights the same way). GPS_RAW_INT is
    for readiness (:mod:`companion.app.readiness`); ArduPilot's EKF_STATUS_REPORT is asked for
    by the core once the autopilot is known (:func:`~companion.app.readiness.readiness_requests`).
    """
    rate = rate_hz
    return (
        (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, rate),
        (mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS, rate),
        (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, rate * 2),
        (mavlink2.MAVLINK_MSG_ID_VFR_HUD, rate * 2),
        (mavlink2.MAVLINK_MSG_ID_ATTITUDE, rate * 2),
        (mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU, rate * 2),
        (mavlink2.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, rate),
        (mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, rate),
        (mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT, rate),
    )
