"""Constants, the flight :class:`Phase` and small numeric helpers shared by the vehicle modules.

Examples
--------
>>> alt_rel(60.0, None, default_relative=False)
50.0
>>> clamp_int(float("inf"), 0, 100)
100
"""

from __future__ import annotations

import enum
import math

from companion.mavlink.dialect import mavlink2

M = mavlink2
PHYSICS_DT_S = 0.05
"""Physics step (20 Hz); telemetry intervals shorter than this are raised to it."""
HOVER_AIRSPEED_M_S = 0.1
"""Airspeed at which hover power is evaluated (the energy model needs a positive speed)."""
GROUND_AMSL_M = 10.0
"""Ground (and rooftop pad) altitude above mean sea level for every node."""
SIGNING_EPOCH_UNIX_S = 1420070400.0
"""MAVLink 2 signing timestamps count 10 µs units from 2015-01-01."""
MAX_TARGET_DISTANCE_M = 100_000.0
"""Position targets farther than this from home are denied."""
MAX_ALT_M = 1000.0

RELATIVE_FRAMES = {
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
AMSL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
INT32_MAX = 2**31 - 1


class Phase(enum.Enum):
    """Where the vehicle is in its flight."""

    LANDED = "landed"
    TAKEOFF = "takeoff"
    AIRBORNE = "airborne"
    LANDING = "landing"
    FALLING = "falling"
    """Hard failure: emergency descent."""
    STOPPED = "stopped"
    """Hard failure, on the ground: cannot be armed again."""


def clamp_int(v: float, lo: int, hi: int) -> int:
    """``v`` rounded and clamped to ``lo..hi`` (infinities and NaN go to a bound)."""
    if not math.isfinite(v):
        return lo if v < 0 else hi
    return int(max(lo, min(hi, round(v))))


def finite(*xs: float) -> bool:
    """All of ``xs`` are finite."""
    return all(math.isfinite(x) for x in xs)


def alt_rel(z: float, frame: int | None, default_relative: bool) -> float | None:
    """Relative altitude of a command's altitude in ``frame`` (None: unsupported frame)."""
    if frame is None:
        return z if default_relative else z - GROUND_AMSL_M
    if frame in RELATIVE_FRAMES:
        return z
    if frame in AMSL_FRAMES:
        return z - GROUND_AMSL_M
    return None


def lat_e7(lat_deg: float) -> int:
    """A latitude in the wire's 1e-7 degree units."""
    return clamp_int(lat_deg * 1e7, -900000000, 900000000)


def lon_e7(lon_deg: float) -> int:
    """A longitude in the wire's 1e-7 degree units."""
    return clamp_int(lon_deg * 1e7, -1800000000, 1800000000)


def mm_i32(m: float) -> int:
    """A length in metres as int32 millimetres."""
    return clamp_int(m * 1000.0, -(2**31), 2**31 - 1)
