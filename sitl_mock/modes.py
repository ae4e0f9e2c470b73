"""Which flight modes the mock supports, and what it does in each (its *behaviour*).

Mode numbers and names come from the project's one table, :mod:`companion.mavlink.modes`
(ArduPilot Copter numbers in ``custom_mode``; PX4 ``main_mode << 16 | sub_mode << 24``); this
module only says which of them the mock flies and how.

Examples
--------
>>> custom_mode(Autopilot.PX4, Behaviour.LAND)
100925440
>>> behaviour_of(Autopilot.ARDUPILOT, 4)
<Behaviour.GUIDED: 'guided'>
"""

from __future__ import annotations

import enum

from companion.mavlink.modes import (
    COPTER_MODES,
    MAV_AUTOPILOT_PX4,
    custom_mode_of,
    px4_custom_mode,
)


class Autopilot(enum.Enum):
    """The autopilot the mock imitates."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


class Behaviour(enum.Enum):
    """What the mock does in a mode."""

    HOLD = "hold"
    GUIDED = "guided"
    TAKEOFF = "takeoff"
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"


_AP_BEHAVIOUR: dict[str, Behaviour] = {
    "STABILIZE": Behaviour.HOLD,
    "ACRO": Behaviour.HOLD,
    "ALT_HOLD": Behaviour.HOLD,
    "AUTO": Behaviour.MISSION,
    "GUIDED": Behaviour.GUIDED,
    "LOITER": Behaviour.HOLD,
    "RTL": Behaviour.RTL,
    "CIRCLE": Behaviour.HOLD,
    "LAND": Behaviour.LAND,
    "POSHOLD": Behaviour.HOLD,
    "BRAKE": Behaviour.HOLD,
    "SMART_RTL": Behaviour.RTL,
}
_PX4_BEHAVIOUR: dict[str, Behaviour] = {
    "MANUAL": Behaviour.HOLD,
    "ALTCTL": Behaviour.HOLD,
    "POSCTL": Behaviour.HOLD,
    "AUTO.READY": Behaviour.HOLD,
    "AUTO.TAKEOFF": Behaviour.TAKEOFF,
    "AUTO.LOITER": Behaviour.HOLD,
    "AUTO.MISSION": Behaviour.MISSION,
    "AUTO.RTL": Behaviour.RTL,
    "AUTO.LAND": Behaviour.LAND,
    "ACRO": Behaviour.HOLD,
    "OFFBOARD": Behaviour.GUIDED,
    "STABILIZED": Behaviour.HOLD,
}
_QUAD = 2  # MAV_TYPE_QUADROTOR: the mock is a copter


def px4_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` for a main and sub mode."""
    return px4_custom_mode(main, sub)


AP_MODES: dict[int, tuple[str, Behaviour]] = {
    number: (name, _AP_BEHAVIOUR[name])
    for number, name in COPTER_MODES.items()
    if name in _AP_BEHAVIOUR
}
"""ArduPilot Copter mode numbers (``custom_mode``) the mock flies."""

PX4_MODES: dict[int, tuple[str, Behaviour]] = {
    custom_mode_of(MAV_AUTOPILOT_PX4, _QUAD, name): (name, behaviour)
    for name, behaviour in _PX4_BEHAVIOUR.items()
}
"""PX4 modes (``custom_mode`` = main << 16 | sub << 24) the mock flies."""

_AP_DEFAULT = {
    Behaviour.HOLD: 5,
    Behaviour.GUIDED: 4,
    Behaviour.TAKEOFF: 4,
    Behaviour.MISSION: 3,
    Behaviour.RTL: 6,
    Behaviour.LAND: 9,
}
_PX4_DEFAULT = {
    Behaviour.HOLD: px4_mode(4, 3),
    Behaviour.GUIDED: px4_mode(4, 3),  # PX4 flies DO_REPOSITION in Hold
    Behaviour.TAKEOFF: px4_mode(4, 2),
    Behaviour.MISSION: px4_mode(4, 4),
    Behaviour.RTL: px4_mode(4, 5),
    Behaviour.LAND: px4_mode(4, 6),
}

INITIAL_MODE = {Autopilot.ARDUPILOT: 0, Autopilot.PX4: px4_mode(4, 3)}
"""Mode at boot: STABILIZE on ArduPilot, Hold (AUTO.LOITER) on PX4."""


def modes(autopilot: Autopilot) -> dict[int, tuple[str, Behaviour]]:
    """The mode table of an autopilot."""
    return AP_MODES if autopilot is Autopilot.ARDUPILOT else PX4_MODES


def custom_mode(autopilot: Autopilot, behaviour: Behaviour) -> int:
    """The mode an autopilot reports when it switches to ``behaviour`` on its own."""
    table = _AP_DEFAULT if autopilot is Autopilot.ARDUPILOT else _PX4_DEFAULT
    return table[behaviour]


def behaviour_of(autopilot: Autopilot, mode: int) -> Behaviour | None:
    """The behaviour of a reported mode, ``None`` if the autopilot has no such mode."""
    entry = modes(autopilot).get(mode)
    return entry[1] if entry else None


def mode_name(autopilot: Autopilot, mode: int) -> str:
    """Human-readable mode name."""
    entry = modes(autopilot).get(mode)
    return entry[0] if entry else f"UNKNOWN({mode})"
