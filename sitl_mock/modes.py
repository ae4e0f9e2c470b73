"""Flight modes as ArduPilot Copter and PX4 report them in HEARTBEAT, and what the mock does.

ArduPilot puts its mode number in ``custom_mode``; PX4 packs ``main_mode << 16 | sub_mode << 24``.
Each reported mode maps to one mock *behaviour*.

Examples
--------
>>> custom_mode(Autopilot.PX4, Behaviour.LAND)
100925440
>>> behaviour_of(Autopilot.ARDUPILOT, 4)
<Behaviour.GUIDED: 'guided'>
"""

from __future__ import annotations

import enum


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


AP_MODES: dict[int, tuple[str, Behaviour]] = {
    0: ("STABILIZE", Behaviour.HOLD),
    1: ("ACRO", Behaviour.HOLD),
    2: ("ALT_HOLD", Behaviour.HOLD),
    3: ("AUTO", Behaviour.MISSION),
    4: ("GUIDED", Behaviour.GUIDED),
    5: ("LOITER", Behaviour.HOLD),
    6: ("RTL", Behaviour.RTL),
    7: ("CIRCLE", Behaviour.HOLD),
    9: ("LAND", Behaviour.LAND),
    16: ("POSHOLD", Behaviour.HOLD),
    17: ("BRAKE", Behaviour.HOLD),
    21: ("SMART_RTL", Behaviour.RTL),
}
"""ArduPilot Copter mode numbers (``custom_mode``)."""


def px4_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` for a main and sub mode."""
    return (main << 16) | (sub << 24)


PX4_MODES: dict[int, tuple[str, Behaviour]] = {
    px4_mode(1): ("MANUAL", Behaviour.HOLD),
    px4_mode(2): ("ALTCTL", Behaviour.HOLD),
    px4_mode(3): ("POSCTL", Behaviour.HOLD),
    px4_mode(4, 1): ("AUTO.READY", Behaviour.HOLD),
    px4_mode(4, 2): ("AUTO.TAKEOFF", Behaviour.TAKEOFF),
    px4_mode(4, 3): ("AUTO.LOITER", Behaviour.HOLD),
    px4_mode(4, 4): ("AUTO.MISSION", Behaviour.MISSION),
    px4_mode(4, 5): ("AUTO.RTL", Behaviour.RTL),
    px4_mode(4, 6): ("AUTO.LAND", Behaviour.LAND),
    px4_mode(5): ("ACRO", Behaviour.HOLD),
    px4_mode(6): ("OFFBOARD", Behaviour.GUIDED),
    px4_mode(7): ("STABILIZED", Behaviour.HOLD),
}
"""PX4 modes (``custom_mode`` = main << 16 | sub << 24)."""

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
