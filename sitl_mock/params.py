"""Typed autopilot parameters and the parameter protocol of the mock vehicle.

The tables are in :mod:`sitl_mock.param_defs` (real names, MAV_PARAM_TYPEs and defaults).
On the wire PARAM_VALUE / PARAM_SET carry a float, encoded as each stack does (MAVLink
Parameter Protocol, "Parameter encoding"):

* ArduPilot, C-cast (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST``): the float holds the
  numeric value (an INT16 1 is sent as 1.0);
* PX4, bytewise (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): the float's four bytes
  hold the little-endian int32 (an INT32 1 is sent as the float whose bytes are 01 00 00 00).

Setting a value outside its range, outside its integer type, not integral for an integer type,
or a read-only one is rejected: the vehicle answers with the unchanged value (to the requester
only); an accepted change is announced on every link. The ``on_param_*`` functions are the
vehicle's parameter-protocol handlers.

Examples
--------
>>> from sitl_mock.modes import Autopilot
>>> t = ParamTable.for_autopilot(Autopilot.PX4, sysid=2, cruise_m_s=10.0, capacity_mah=4480)
>>> t.set("MPC_XY_CRUISE", 12.0)
True
>>> t.set("MPC_XY_CRUISE", 99.0)
False
>>> t.get("MPC_XY_CRUISE")
12.0
>>> wire = t.encode("MAV_SYS_ID")
>>> struct.pack("<f", wire)
b'\\x02\\x00\\x00\\x00'
>>> t.decode("MAV_SYS_ID", wire)
2.0
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING, Any

from companion.core.flight_phases import DEFAULT_PHASES
from sitl_mock import param_defs
from sitl_mock.common import M
from sitl_mock.modes import Autopilot
from sitl_mock.param_defs import INT_RANGE, Airframe, ParamSpec
from sitl_mock.routing import REPLY, Link

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

__all__ = ["ParamSpec", "ParamTable"]


class ParamTable:
    """Named, typed parameters in a fixed order (the index of PARAM_VALUE)."""

    def __init__(self, specs: list[ParamSpec], bytewise: bool = False) -> None:
        self.specs = specs
        self.bytewise = bytewise
        """PX4's encoding of integers on the wire (else ArduPilot's C cast)."""
        self._index = {s.name: i for i, s in enumerate(specs)}
        self.values = {s.name: float(round(s.default) if s.is_int else s.default) for s in specs}

    @classmethod
    def for_autopilot(
        cls,
        autopilot: Autopilot,
        sysid: int,
        cruise_m_s: float,
        capacity_mah: float,
        max_speed_m_s: float = 33.0,
        accel_m_s2: float = DEFAULT_PHASES.accel_m_s2,
        cells: int = 4,
        wpnav_speed_m_s: float | None = None,
    ) -> ParamTable:
        """The parameters of an ArduPilot Copter or a PX4 multicopter (ArduCopter's WPNAV_SPEED
        is ``wpnav_speed_m_s``, by default ``max_speed_m_s``: see :mod:`sitl_mock.param_defs`)."""
        a = Airframe(
            sysid=sysid,
            cruise_m_s=cruise_m_s,
            climb_m_s=DEFAULT_PHASES.climb_rate_m_s,
            descent_m_s=DEFAULT_PHASES.descent_rate_m_s,
            capacity_mah=capacity_mah,
            max_speed_m_s=max_speed_m_s,
            accel_m_s2=accel_m_s2,
            cells=cells,
            wpnav_speed_m_s=wpnav_speed_m_s,
        )
        if autopilot is Autopilot.ARDUPILOT:
            return cls(param_defs.ardupilot(a))
        return cls(param_defs.px4(a), bytewise=True)

    def __len__(self) -> int:
        return len(self.specs)

    def index(self, name: str) -> int | None:
        """Index of a parameter, ``None`` if unknown."""
        return self._index.get(name)

    def name_at(self, index: int) -> str | None:
        """Name at an index, ``None`` if out of range."""
        return self.specs[index].name if 0 <= index < len(self.specs) else None

    def spec(self, name: str) -> ParamSpec:
        """A parameter's spec (``KeyError`` if unknown)."""
        return self.specs[self._index[name]]

    def get(self, name: str) -> float:
        """A parameter's value (``KeyError`` if unknown)."""
        return self.values[name]

    def set(self, name: str, value: float) -> bool:
        """Set if known, writable, in range (and integral for an integer); whether it was taken."""
        i = self._index.get(name)
        if i is None or not math.isfinite(value):
            return False
        spec = self.specs[i]
        if spec.readonly or not (spec.min_value <= value <= spec.max_value):
            return False
        if spec.is_int:
            lo, hi = INT_RANGE[spec.ptype]
            if value != round(value) or not lo <= value <= hi:
                return False
        self.values[name] = float(value)
        return True

    def encode(self, name: str) -> float:
        """The wire float of a parameter (C cast, or PX4's bytewise int32)."""
        value = self.values[name]
        if self.bytewise and self.spec(name).is_int:
            (wire,) = struct.unpack("<f", struct.pack("<i", int(value)))
            return float(wire)
        return value

    def decode(self, name: str, wire: float) -> float:
        """The value a PARAM_SET's float means for this parameter (NaN: not a number)."""
        if self.bytewise and self.spec(name).is_int:
            try:
                (value,) = struct.unpack("<i", struct.pack("<f", wire))
            except (OverflowError, struct.error):
                return math.nan
            return float(value)
        return wire

    # --- meaning, independent of the autopilot's naming ----------------------------------------

    def cruise_m_s(self) -> float:
        """Default horizontal speed."""
        if "WPNAV_SPEED" in self.values:
            return self.values["WPNAV_SPEED"] / 100.0
        return self.values["MPC_XY_CRUISE"]

    def top_speed_m_s(self, airframe_max_m_s: float) -> float:
        """The fastest the vehicle flies, whatever DO_CHANGE_SPEED asks.

        ArduCopter: DO_CHANGE_SPEED sets the position controller's speed with no upper bound
        (``GCS_Mavlink.cpp`` -> ``AC_WPNav::set_speed_xy``, see
        :mod:`companion.core.autopilot_limits`); the airframe caps it where drag balances the
        lean, ``g·tan(ANGLE_MAX)``. With the SITL's linear drag that is ``terminal velocity ×
        tan(ANGLE_MAX)`` (``SIM_Frame.cpp``); the mock's airframe reaches ``airframe_max_m_s``
        at 45° (ANGLE_MAX 4500), so ``airframe_max × tan(ANGLE_MAX)``. PX4: MPC_XY_VEL_MAX
        caps any commanded speed in AUTO (its parameter reference), below the airframe's top.

        Examples
        --------
        >>> from sitl_mock.modes import Autopilot
        >>> t = ParamTable.for_autopilot(Autopilot.ARDUPILOT, 1, 5.0, 3300, max_speed_m_s=15.0)
        >>> round(t.top_speed_m_s(15.0), 2)
        15.0
        >>> t.set("ANGLE_MAX", 3000)
        True
        >>> round(t.top_speed_m_s(15.0), 2)
        8.66
        """
        if "ANGLE_MAX" in self.values:
            lean = math.radians(min(self.values["ANGLE_MAX"], 8000.0) / 100.0)
            return airframe_max_m_s * math.tan(lean)
        return min(airframe_max_m_s, self.values["MPC_XY_VEL_MAX"])

    def accel_m_s2(self, default: float) -> float:
        """Horizontal acceleration limit (WPNAV_ACCEL cm/s/s, MPC_ACC_HOR m/s/s)."""
        if "WPNAV_ACCEL" in self.values:
            return self.values["WPNAV_ACCEL"] / 100.0
        return self.values.get("MPC_ACC_HOR", default)

    def climb_m_s(self) -> float:
        """Climb rate."""
        if "WPNAV_SPEED_UP" in self.values:
            return self.values["WPNAV_SPEED_UP"] / 100.0
        return self.values["MPC_Z_VEL_MAX_UP"]

    def descent_m_s(self) -> float:
        """Descent rate."""
        if "WPNAV_SPEED_DN" in self.values:
            return self.values["WPNAV_SPEED_DN"] / 100.0
        return self.values["MPC_Z_VEL_MAX_DN"]

    def rtl_alt_m(self) -> float:
        """Return altitude above home."""
        if "RTL_ALT" in self.values:
            return self.values["RTL_ALT"] / 100.0
        return self.values["RTL_RETURN_ALT"]

    def takeoff_alt_m(self) -> float:
        """Default take-off altitude (PX4's MIS_TAKEOFF_ALT; ArduPilot: 2.5 m)."""
        return self.values.get("MIS_TAKEOFF_ALT", 2.5)

    def disarm_delay_s(self) -> float:
        """Auto-disarm delay after landing (negative or 0: never)."""
        return self.values.get("DISARM_DELAY", self.values.get("COM_DISARM_LAND", 2.0))

    def preflight_disarm_s(self) -> float:
        """Auto-disarm delay when armed on the ground without taking off (0 or less: never)."""
        return self.values.get("DISARM_DELAY", self.values.get("COM_DISARM_PRFLT", 10.0))


# === the parameter protocol ===


def param_value(v: Vehicle, name: str, to: Link | None = REPLY) -> None:
    """Emit PARAM_VALUE for ``name`` (to the requesting link unless ``to`` says otherwise)."""
    t = v.params
    i = t.index(name)
    assert i is not None
    spec = t.specs[i]
    v._emit(
        M.MAVLink_param_value_message(name.encode("ascii"), t.encode(name), spec.ptype, len(t), i),
        to=to,
    )


def on_param_request_list(v: Vehicle, m: Any) -> None:
    for spec in v.params.specs:
        param_value(v, spec.name)


def param_name(raw: Any) -> str:
    """A PARAM_* message's ``param_id`` as text (trailing NULs removed)."""
    if isinstance(raw, bytes):
        return raw.decode("ascii", "replace").rstrip("\x00")
    return str(raw).rstrip("\x00")


def on_param_request_read(v: Vehicle, m: Any) -> None:
    name: str | None
    name = v.params.name_at(m.param_index) if m.param_index >= 0 else param_name(m.param_id)
    if name is None or v.params.index(name) is None:
        v._count("malformed", f"unknown parameter {m.param_id!r}/{m.param_index}")
        return
    param_value(v, name)


def on_param_set(v: Vehicle, m: Any) -> None:
    name = param_name(m.param_id)
    if v.params.index(name) is None:
        v._count("malformed", f"unknown parameter {name!r}")
        return
    value = v.params.decode(name, float(m.param_value))
    if v.params.set(name, value):
        v._apply_rate_params()
        if name in ("WPNAV_SPEED", "MPC_XY_CRUISE"):
            v.pm.set_speed(v.params.cruise_m_s())
        param_value(v, name, to=None)  # a changed value is announced on every link
        return
    param_value(v, name)  # refused: the requester gets the unchanged value
