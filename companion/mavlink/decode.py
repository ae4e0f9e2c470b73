"""Typed telemetry decoders with ONE rule for unknown values (pure: message in, value out).

Every package reads vehicle telemetry through these functions, so "unknown" means the same thing
everywhere. They take a decoded pymavlink message (any object with the MAVLink field names) and
return an immutable value (a ``NamedTuple`` rather than a frozen dataclass: the ground link's
replay decodes one per message on its hot path) with SI units in the field names; a value the
autopilot did not send is ``None``, never a sentinel. The sentinels are the MAVLink spec's:

====================================  =================================  ===================
Field                                 Unknown / not sent                 Note
====================================  =================================  ===================
SYS_STATUS ``voltage_battery``        UINT16_MAX (and 0: no reading)     mV
SYS_STATUS/BATTERY_STATUS current     -1 = not measured                  other negatives:
                                                                         charging
``battery_remaining``                 -1                                 %
BATTERY_STATUS ``voltages[i]``        UINT16_MAX = cell not used         mV
BATTERY_STATUS ``voltages_ext[i]``    0 = cell not used                  mV
BATTERY_STATUS consumed mAh / hJ      -1                                 mAh, hJ
GPS_RAW_INT ``satellites_visible``    255                                count
GPS_RAW_INT ``eph``/``epv``/``vel``   UINT16_MAX                         cm, cm/s
GPS_RAW_INT ``cog``                   UINT16_MAX                         cdeg
GLOBAL_POSITION_INT ``hdg``           UINT16_MAX                         cdeg
====================================  =================================  ===================

Examples
--------
>>> from companion.mavlink.dialect import mavlink2
>>> m = mavlink2.MAVLink_sys_status_message(0, 0, 0, 500, 12100, -250, 80, 0, 0, 0, 0, 0, 0)
>>> sys_status(m).battery
Battery(voltage_v=12.1, current_a=-2.5, remaining_pct=80.0)
>>> sys_status(m).battery.power_w
-30.25
>>> unknown = mavlink2.MAVLink_sys_status_message(0, 0, 0, 500, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
>>> sys_status(unknown).battery
Battery(voltage_v=None, current_a=None, remaining_pct=None)
"""

from __future__ import annotations

from typing import Any, Final, NamedTuple

from companion.mavlink.modes import MAV_MODE_FLAG_SAFETY_ARMED, mode_name

__all__ = [
    "CURRENT_NOT_MEASURED",
    "UINT16_MAX",
    "Attitude",
    "Battery",
    "BatteryStatus",
    "EkfStatus",
    "ExtendedSysState",
    "GlobalPosition",
    "GpsRaw",
    "Heartbeat",
    "SysStatus",
    "VfrHud",
    "attitude",
    "battery_status",
    "current_a",
    "ekf_status",
    "extended_sys_state",
    "global_position",
    "gps_raw",
    "heartbeat",
    "sys_status",
    "vfr_hud",
]

UINT16_MAX: Final = 0xFFFF
CURRENT_NOT_MEASURED: Final = -1
"""``current_battery`` (cA) meaning "not measured"; any other negative value is charging."""
_SATS_UNKNOWN: Final = 255


def current_a(current_ca: int) -> float | None:
    """``current_battery`` (cA) in amperes: -1 is "not measured", other negatives charge.

    >>> current_a(-1) is None, current_a(-150), current_a(2500)
    (True, -1.5, 25.0)
    """
    return None if current_ca == CURRENT_NOT_MEASURED else current_ca / 100.0


def _pct(value: int) -> float | None:
    return float(value) if value >= 0 else None


def _u16(value: int, scale: float) -> float | None:
    return None if value == UINT16_MAX else value * scale


class Battery(NamedTuple):
    """One battery reading (SYS_STATUS or BATTERY_STATUS); ``None`` = not sent.

    Attributes
    ----------
    voltage_v : float | None
        Pack voltage.
    current_a : float | None
        Current out of the pack; negative while charging.
    remaining_pct : float | None
        Remaining capacity, 0..100.
    """

    voltage_v: float | None
    current_a: float | None
    remaining_pct: float | None

    @property
    def power_w(self) -> float | None:
        """Voltage × current, when both are known (negative while charging)."""
        if self.voltage_v is None or self.current_a is None:
            return None
        return self.voltage_v * self.current_a


class SysStatus(NamedTuple):
    """SYS_STATUS: the battery and the onboard sensor bit masks (MAV_SYS_STATUS_SENSOR)."""

    battery: Battery
    sensors_present: int
    sensors_enabled: int
    sensors_health: int
    load_pct: float

    @property
    def unhealthy_sensors(self) -> int:
        """Bits of sensors present and enabled but not healthy."""
        return self.sensors_present & self.sensors_enabled & ~self.sensors_health


def sys_status(m: Any) -> SysStatus:
    """Decode SYS_STATUS (voltage UINT16_MAX or 0 = unknown; current -1 = not measured)."""
    mv = int(m.voltage_battery)
    volts = None if mv in (0, UINT16_MAX) else mv / 1000.0
    battery = Battery(volts, current_a(int(m.current_battery)), _pct(int(m.battery_remaining)))
    return SysStatus(
        battery,
        int(m.onboard_control_sensors_present),
        int(m.onboard_control_sensors_enabled),
        int(m.onboard_control_sensors_health),
        int(m.load) / 10.0,
    )


class BatteryStatus(NamedTuple):
    """BATTERY_STATUS of one battery.

    Attributes
    ----------
    battery_id : int
        Which battery (0 is the main pack).
    battery : Battery
        Voltage (sum of the used cells), current, remaining.
    cell_voltages_v : tuple[float, ...]
        The cells in use (cells 1-10 and the extension cells 11-14).
    consumed_mah, consumed_hj : float | None
        Charge / energy consumed since boot (-1 = not sent).
    charge_state : int
        MAV_BATTERY_CHARGE_STATE.
    """

    battery_id: int
    battery: Battery
    cell_voltages_v: tuple[float, ...]
    consumed_mah: float | None
    consumed_hj: float | None
    charge_state: int


def battery_status(m: Any) -> BatteryStatus:
    """Decode BATTERY_STATUS (cells UINT16_MAX / extension cells 0 = unused)."""
    cells = [v / 1000.0 for v in m.voltages if v != UINT16_MAX]
    cells += [v / 1000.0 for v in (getattr(m, "voltages_ext", None) or ()) if v]
    total = sum(cells)
    volts = total if cells and total > 0 else None
    mah, hj = int(m.current_consumed), int(m.energy_consumed)
    return BatteryStatus(
        int(m.id),
        Battery(volts, current_a(int(m.current_battery)), _pct(int(m.battery_remaining))),
        tuple(cells),
        None if mah == -1 else float(mah),
        None if hj == -1 else float(hj),
        int(getattr(m, "charge_state", 0)),
    )


class GpsRaw(NamedTuple):
    """GPS_RAW_INT; ``None`` = not sent (satellites 255, UINT16_MAX accuracies/speeds)."""

    fix_type: int
    satellites: int | None
    eph_m: float | None
    epv_m: float | None
    lat_deg: float
    lon_deg: float
    alt_m: float
    ground_speed_m_s: float | None
    course_deg: float | None


def gps_raw(m: Any) -> GpsRaw:
    """Decode GPS_RAW_INT."""
    sats = int(m.satellites_visible)
    return GpsRaw(
        int(m.fix_type),
        None if sats == _SATS_UNKNOWN else sats,
        _u16(int(m.eph), 0.01),
        _u16(int(m.epv), 0.01),
        m.lat / 1e7,
        m.lon / 1e7,
        m.alt / 1000.0,
        _u16(int(m.vel), 0.01),
        _u16(int(m.cog), 0.01),
    )


class GlobalPosition(NamedTuple):
    """GLOBAL_POSITION_INT (heading UINT16_MAX = unknown; lat = lon = 0: no position yet)."""

    time_boot_ms: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    relative_alt_m: float
    vel_n_m_s: float
    vel_e_m_s: float
    vel_d_m_s: float
    heading_deg: float | None

    @property
    def has_position(self) -> bool:
        """False while lat and lon are both 0 (no fix reported yet)."""
        return self.lat_deg != 0.0 or self.lon_deg != 0.0


def global_position(m: Any) -> GlobalPosition:
    """Decode GLOBAL_POSITION_INT."""
    hdg = m.hdg
    return GlobalPosition(
        m.time_boot_ms,
        m.lat / 1e7,
        m.lon / 1e7,
        m.alt / 1000.0,
        m.relative_alt / 1000.0,
        m.vx / 100.0,
        m.vy / 100.0,
        m.vz / 100.0,
        None if hdg == UINT16_MAX else hdg * 0.01,
    )


class VfrHud(NamedTuple):
    """VFR_HUD."""

    airspeed_m_s: float
    groundspeed_m_s: float
    heading_deg: float
    throttle_pct: float
    alt_m: float
    climb_m_s: float


def vfr_hud(m: Any) -> VfrHud:
    """Decode VFR_HUD."""
    return VfrHud(m.airspeed, m.groundspeed, float(m.heading), float(m.throttle), m.alt, m.climb)


class Attitude(NamedTuple):
    """ATTITUDE (radians, rad/s)."""

    time_boot_ms: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float


def attitude(m: Any) -> Attitude:
    """Decode ATTITUDE."""
    return Attitude(m.time_boot_ms, m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed)


class Heartbeat(NamedTuple):
    """HEARTBEAT with the mode named by :func:`companion.mavlink.modes.mode_name`."""

    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    armed: bool
    mode: str


def heartbeat(m: Any) -> Heartbeat:
    """Decode HEARTBEAT."""
    base, custom = int(m.base_mode), int(m.custom_mode)
    mav_type, autopilot = int(m.type), int(m.autopilot)
    return Heartbeat(
        mav_type,
        autopilot,
        base,
        custom,
        int(m.system_status),
        bool(base & MAV_MODE_FLAG_SAFETY_ARMED),
        mode_name(autopilot, mav_type, base, custom),
    )


class ExtendedSysState(NamedTuple):
    """EXTENDED_SYS_STATE: MAV_VTOL_STATE and MAV_LANDED_STATE."""

    vtol_state: int
    landed_state: int


def extended_sys_state(m: Any) -> ExtendedSysState:
    """Decode EXTENDED_SYS_STATE."""
    return ExtendedSysState(int(m.vtol_state), int(m.landed_state))


class EkfStatus(NamedTuple):
    """EKF_STATUS_REPORT (ArduPilot): EKF_STATUS_FLAGS and the variances (1.0 = at the limit)."""

    flags: int
    velocity_variance: float
    pos_horiz_variance: float
    pos_vert_variance: float
    compass_variance: float
    terrain_alt_variance: float


def ekf_status(m: Any) -> EkfStatus:
    """Decode EKF_STATUS_REPORT."""
    return EkfStatus(
        int(m.flags),
        float(m.velocity_variance),
        float(m.pos_horiz_variance),
        float(m.pos_vert_variance),
        float(m.compass_variance),
        float(m.terrain_alt_variance),
    )
