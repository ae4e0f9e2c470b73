"""A few real autopilot parameters, with their units and ranges, for the parameter protocol.

Values are floats on the wire (``MAV_PARAM_TYPE_REAL32``); setting one outside its range or a
read-only one is rejected (the vehicle answers with the unchanged value, as autopilots do).
The ``on_param_*`` functions are the vehicle's parameter-protocol handlers.

Examples
--------
>>> from sitl_mock.modes import Autopilot
from sitl_mock.routing import REPLY, Link
>>> t = ParamTable.for_autopilot(Autopilot.PX4, sysid=2, cruise_m_s=10.0, capacity_mah=4480)
>>> t.set("MPC_XY_CRUISE", 12.0)
True
>>> t.set("MPC_XY_CRUISE", 99.0)
False
>>> t.get("MPC_XY_CRUISE")
12.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from companion.core.flight_phases import DEFAULT_PHASES
from sitl_mock.common import M, finite
from sitl_mock.modes import Autopilot
from sitl_mock.routing import REPLY, Link

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

_CLIMB_M_S = DEFAULT_PHASES.climb_rate_m_s
"""Default climb rate (the planners' leg profile)."""
_DESCENT_M_S = DEFAULT_PHASES.descent_rate_m_s
"""Default descent rate (the planners' leg profile)."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter's name, range and meaning."""

    name: str
    min_value: float
    max_value: float
    readonly: bool = False
    doc: str = ""


class ParamTable:
    """Named parameters in a fixed order (the index of PARAM_VALUE)."""

    def __init__(self, specs: list[ParamSpec], values: dict[str, float]) -> None:
        self.specs = specs
        self._index = {s.name: i for i, s in enumerate(specs)}
        self.values = {s.name: float(values[s.name]) for s in specs}

    @classmethod
    def for_autopilot(
        cls,
        autopilot: Autopilot,
        sysid: int,
        cruise_m_s: float,
        capacity_mah: float,
        max_speed_m_s: float = 33.0,
    ) -> ParamTable:
        """The parameters of an ArduPilot Copter or a PX4 multicopter."""
        if autopilot is Autopilot.ARDUPILOT:
            specs = [
                ParamSpec("SYSID_THISMAV", 1, 255, readonly=True, doc="system id"),
                ParamSpec("WPNAV_SPEED", 20, max_speed_m_s * 100, doc="cruise speed, cm/s"),
                ParamSpec("WPNAV_SPEED_UP", 10, 1000, doc="climb rate, cm/s"),
                ParamSpec("WPNAV_SPEED_DN", 10, 500, doc="descent rate, cm/s"),
                ParamSpec("RTL_ALT", 200, 300000, doc="return altitude, cm"),
                ParamSpec("BATT_CAPACITY", 0, 1_000_000, doc="battery capacity, mAh"),
                ParamSpec("DISARM_DELAY", 0, 127, doc="auto-disarm after landing, s"),
            ]
            values = {
                "SYSID_THISMAV": sysid,
                "WPNAV_SPEED": cruise_m_s * 100,
                "WPNAV_SPEED_UP": _CLIMB_M_S * 100,
                "WPNAV_SPEED_DN": _DESCENT_M_S * 100,
                "RTL_ALT": 3000,
                "BATT_CAPACITY": capacity_mah,
                "DISARM_DELAY": 2,
            }
        else:
            specs = [
                ParamSpec("MAV_SYS_ID", 1, 255, readonly=True, doc="system id"),
                ParamSpec("MPC_XY_CRUISE", 3, max_speed_m_s, doc="cruise speed, m/s"),
                ParamSpec("MPC_Z_VEL_MAX_UP", 0.5, 10, doc="climb rate, m/s"),
                ParamSpec("MPC_Z_VEL_MAX_DN", 0.5, 5, doc="descent rate, m/s"),
                ParamSpec("MIS_TAKEOFF_ALT", 0, 500, doc="default take-off altitude, m"),
                ParamSpec("RTL_RETURN_ALT", 0, 3000, doc="return altitude, m"),
                ParamSpec("BAT1_CAPACITY", -1, 1_000_000, doc="battery capacity, mAh"),
                ParamSpec("COM_DISARM_LAND", -1, 20, doc="auto-disarm after landing, s"),
            ]
            values = {
                "MAV_SYS_ID": sysid,
                "MPC_XY_CRUISE": cruise_m_s,
                "MPC_Z_VEL_MAX_UP": _CLIMB_M_S,
                "MPC_Z_VEL_MAX_DN": _DESCENT_M_S,
                "MIS_TAKEOFF_ALT": 2.5,
                "RTL_RETURN_ALT": 30.0,
                "BAT1_CAPACITY": capacity_mah,
                "COM_DISARM_LAND": 2.0,
            }
        return cls(specs, values)

    def __len__(self) -> int:
        return len(self.specs)

    def index(self, name: str) -> int | None:
        """Index of a parameter, ``None`` if unknown."""
        return self._index.get(name)

    def name_at(self, index: int) -> str | None:
        """Name at an index, ``None`` if out of range."""
        return self.specs[index].name if 0 <= index < len(self.specs) else None

    def get(self, name: str) -> float:
        """A parameter's value (``KeyError`` if unknown)."""
        return self.values[name]

    def set(self, name: str, value: float) -> bool:
        """Set if known, writable and in range; returns whether the value was taken."""
        i = self._index.get(name)
        if i is None:
            return False
        spec = self.specs[i]
        if spec.readonly or not (spec.min_value <= value <= spec.max_value):
            return False
        self.values[name] = float(value)
        return True

    # --- meaning, independent of the autopilot's naming ----------------------------------------

    def cruise_m_s(self) -> float:
        """Default horizontal speed."""
        if "WPNAV_SPEED" in self.values:
            return self.values["WPNAV_SPEED"] / 100.0
        return self.values["MPC_XY_CRUISE"]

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


# === the parameter protocol ===


def param_value(v: Vehicle, name: str, to: Link | None = REPLY) -> None:
    """Emit PARAM_VALUE for ``name`` (to the requesting link unless ``to`` says otherwise)."""
    i = v.params.index(name)
    assert i is not None
    v._emit(
        M.MAVLink_param_value_message(
            name.encode("ascii"),
            v.params.get(name),
            M.MAV_PARAM_TYPE_REAL32,
            len(v.params),
            i,
        ),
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
    if finite(m.param_value) and v.params.set(name, float(m.param_value)):
        if name in ("WPNAV_SPEED", "MPC_XY_CRUISE"):
            v.pm.set_speed(v.params.cruise_m_s())
        v._apply_rate_params()
        param_value(v, name, to=None)  # a changed value is announced on every link
        return
    param_value(v, name)  # refused: the requester gets the unchanged value
