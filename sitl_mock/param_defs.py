"""The parameters the mock exposes: the stacks' real names, types, defaults and ranges.

Only what companions and ground stations touch (MAVSDK, MAVProxy and QGroundControl read
SYSID_THISMAV / MAV_SYS_ID, ARMING_CHECK, FENCE_*, BATT_* at start-up), plus what the mock flies
by. Sources: ArduPilot Copter "Complete Parameter List" (and the 4.0 SITL probe in
docs/sitl_mock.md: SYSID_THISMAV INT16, ARMING_CHECK INT32, FENCE_ENABLE INT8, RTL_ALT INT16,
BATT_CAPACITY INT32, DISARM_DELAY INT8, LAND_SPEED INT16, WPNAV_SPEED REAL32), PX4 "Parameter
Reference" (v1.15). Values that describe the simulated airframe (cruise, climb, descent,
acceleration, battery capacity and cells) come from the drone profile instead of the stacks'
defaults; so does PX4's MPC_XY_VEL_MAX (the airframe's top speed: the ``paper`` airframe's
33.3 m/s is above PX4's documented 20 m/s maximum, so the mock widens that range).

ArduCopter's WPNAV_SPEED defaults to the airframe's top speed too (unless the mock's cruise is
configured, ``VehicleConfig.cruise_m_s``, as a SITL-like 500 cm/s is): it is what
the companion reads as the envelope's top speed (:mod:`companion.core.autopilot_limits`), so a
mock at its defaults bounds the plan where the airframe does, as PX4's MPC_XY_VEL_MAX does, and
the live composers choose from the same 70-120 km/h set as the offline ones (with the cruise,
105 km/h, the live band stopped at 105). Like MPC_XY_VEL_MAX, its range is widened to the
airframe's top speed (ArduPilot documents 20-2000 cm/s).
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_mock.common import M

INT8, INT16, INT32, REAL32 = (
    M.MAV_PARAM_TYPE_INT8,
    M.MAV_PARAM_TYPE_INT16,
    M.MAV_PARAM_TYPE_INT32,
    M.MAV_PARAM_TYPE_REAL32,
)
INT_RANGE = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(2**31), 2**31 - 1)}
"""What each integer type holds."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, MAV_PARAM_TYPE, range, default and meaning."""

    name: str
    ptype: int
    min_value: float
    max_value: float
    default: float = 0.0
    readonly: bool = False
    doc: str = ""

    @property
    def is_int(self) -> bool:
        """An integer parameter (INT8 / INT16 / INT32)."""
        return bool(self.ptype != REAL32)


@dataclass(frozen=True)
class Airframe:
    """What the simulated airframe sets instead of the stacks' defaults."""

    sysid: int
    cruise_m_s: float
    climb_m_s: float
    descent_m_s: float
    capacity_mah: float
    max_speed_m_s: float
    """The airframe's top speed at a 45° lean (the speed drag allows at ANGLE_MAX 4500)."""
    accel_m_s2: float = 4.0
    wpnav_speed_m_s: float | None = None
    """ArduCopter's WPNAV_SPEED when the mock's cruise is configured (``None``: the top speed)."""
    cells: int = 4


def ardupilot(a: Airframe) -> list[ParamSpec]:
    """ArduCopter parameters (ArduCopter 4.x names, types and defaults)."""
    return [
        ParamSpec("SYSID_THISMAV", INT16, 1, 255, a.sysid, readonly=True, doc="system id"),
        ParamSpec("ARMING_CHECK", INT32, 0, 2**31 - 1, 1, doc="pre-arm checks bitmask (1 all)"),
        ParamSpec("DISARM_DELAY", INT8, 0, 127, 10, doc="auto-disarm on the ground, s"),
        ParamSpec("FENCE_ENABLE", INT8, 0, 1, 0, doc="geofence enabled"),
        ParamSpec("FENCE_TYPE", INT8, 0, 15, 7, doc="fence types bitmask (alt, circle, poly)"),
        ParamSpec("FENCE_ACTION", INT8, 0, 5, 1, doc="breach action (1 RTL or land)"),
        ParamSpec("FENCE_ALT_MAX", REAL32, 10, 1000, 100, doc="maximum altitude, m"),
        ParamSpec("FENCE_RADIUS", REAL32, 30, 10000, 300, doc="circular fence radius, m"),
        ParamSpec("FENCE_MARGIN", REAL32, 1, 10, 2, doc="fence margin, m"),
        ParamSpec("BATT_MONITOR", INT8, 0, 30, 4, doc="battery monitor (4 analog V and I)"),
        ParamSpec("BATT_CAPACITY", INT32, 0, 1_000_000, a.capacity_mah, doc="capacity, mAh"),
        ParamSpec("BATT_LOW_VOLT", REAL32, 0, 100, 10.5, doc="low battery voltage, V"),
        ParamSpec("BATT_CRT_VOLT", REAL32, 0, 100, 0, doc="critical battery voltage, V"),
        ParamSpec("BATT_LOW_MAH", INT32, 0, 1_000_000, 0, doc="low battery capacity, mAh"),
        ParamSpec("BATT_CRT_MAH", INT32, 0, 1_000_000, 0, doc="critical capacity, mAh"),
        ParamSpec("BATT_FS_LOW_ACT", INT8, 0, 5, 0, doc="low battery failsafe action"),
        ParamSpec("BATT_FS_CRT_ACT", INT8, 0, 5, 0, doc="critical battery failsafe action"),
        ParamSpec(
            "WPNAV_SPEED",
            REAL32,
            20,
            a.max_speed_m_s * 100,
            (a.max_speed_m_s if a.wpnav_speed_m_s is None else a.wpnav_speed_m_s) * 100,
            doc="horizontal speed, cm/s (default: the airframe's top speed, see the module)",
        ),
        ParamSpec("WPNAV_SPEED_UP", REAL32, 10, 1000, a.climb_m_s * 100, doc="climb, cm/s"),
        ParamSpec("WPNAV_SPEED_DN", REAL32, 10, 500, a.descent_m_s * 100, doc="descent, cm/s"),
        ParamSpec(
            "WPNAV_ACCEL", REAL32, 50, 500, a.accel_m_s2 * 100, doc="horizontal accel, cm/s/s"
        ),
        ParamSpec("ANGLE_MAX", INT16, 1000, 8000, 4500, doc="maximum lean angle, cdeg"),
        ParamSpec("WPNAV_RADIUS", REAL32, 5, 1000, 200, doc="waypoint radius, cm"),
        ParamSpec("RTL_ALT", INT16, 200, 32767, 1500, doc="return altitude, cm"),
        ParamSpec("LAND_SPEED", INT16, 30, 200, 50, doc="final landing speed, cm/s"),
    ]


def px4(a: Airframe) -> list[ParamSpec]:
    """PX4 multicopter parameters (PX4 v1.15 names, types and defaults)."""
    return [
        ParamSpec("MAV_SYS_ID", INT32, 1, 255, a.sysid, readonly=True, doc="system id"),
        ParamSpec("MPC_XY_CRUISE", REAL32, 3, a.max_speed_m_s, a.cruise_m_s, doc="cruise, m/s"),
        ParamSpec(
            "MPC_XY_VEL_MAX",
            REAL32,
            0,
            max(20.0, a.max_speed_m_s),
            a.max_speed_m_s,
            doc="maximum horizontal speed in AUTO, m/s (caps any commanded speed)",
        ),
        ParamSpec("MPC_ACC_HOR", REAL32, 2, 15, a.accel_m_s2, doc="horizontal accel, m/s/s"),
        ParamSpec("MPC_Z_VEL_MAX_UP", REAL32, 0.5, 10, a.climb_m_s, doc="climb, m/s"),
        ParamSpec("MPC_Z_VEL_MAX_DN", REAL32, 0.5, 5, a.descent_m_s, doc="descent, m/s"),
        ParamSpec("MPC_TKO_SPEED", REAL32, 1, 5, 1.5, doc="takeoff climb rate, m/s"),
        ParamSpec("MPC_LAND_SPEED", REAL32, 0.6, 5, 0.7, doc="landing descent rate, m/s"),
        ParamSpec("MIS_TAKEOFF_ALT", REAL32, 0, 500, 2.5, doc="default take-off altitude, m"),
        ParamSpec("NAV_ACC_RAD", REAL32, 0.05, 200, 10, doc="acceptance radius, m"),
        ParamSpec("NAV_DLL_ACT", INT32, 0, 6, 0, doc="data-link loss action (0 disabled)"),
        ParamSpec("NAV_RCL_ACT", INT32, 0, 6, 2, doc="RC loss action (2 return)"),
        ParamSpec("RTL_RETURN_ALT", REAL32, 0, 150, 60, doc="return altitude, m"),
        ParamSpec("COM_ARM_WO_GPS", INT32, 0, 2, 1, doc="arming without GPS (1 allowed)"),
        ParamSpec("COM_RC_IN_MODE", INT32, 0, 4, 3, doc="manual control input mode"),
        ParamSpec("COM_DISARM_LAND", REAL32, -1, 20, 2, doc="auto-disarm after landing, s"),
        ParamSpec("COM_DISARM_PRFLT", REAL32, -1, 20, 10, doc="auto-disarm without takeoff, s"),
        ParamSpec("BAT1_CAPACITY", REAL32, -1, 100_000, a.capacity_mah, doc="capacity, mAh"),
        ParamSpec("BAT1_N_CELLS", INT32, 1, 16, a.cells, doc="cells in series"),
        ParamSpec("BAT_LOW_THR", REAL32, 0.12, 0.5, 0.15, doc="low battery threshold"),
        ParamSpec("BAT_CRIT_THR", REAL32, 0.05, 0.5, 0.07, doc="critical battery threshold"),
        ParamSpec("GF_ACTION", INT32, 0, 5, 2, doc="geofence breach action (2 hold)"),
        ParamSpec("GF_MAX_HOR_DIST", REAL32, 0, 10000, 0, doc="max horizontal distance, m (0 off)"),
        ParamSpec("GF_MAX_VER_DIST", REAL32, 0, 10000, 0, doc="max vertical distance, m (0 off)"),
    ]
