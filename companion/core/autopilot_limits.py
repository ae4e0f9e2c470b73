"""The autopilot parameters that bound a plan, and the :class:`Envelope` they make (pure).

What caps the horizontal speed
------------------------------
**ArduCopter** (read in the 4.0 source the SITL binary of docs/real_sitl.md was built from,
``ArduCopter V4.0.0-dev``, and unchanged in this respect in 4.1):

* ``GCS_MAVLINK_Copter::handle_command_long_packet`` (``ArduCopter/GCS_Mavlink.cpp``),
  ``MAV_CMD_DO_CHANGE_SPEED``: for any ``param2 > 0`` it calls
  ``copter.wp_nav->set_speed_xy(param2 * 100)`` (``param1`` 2/3: ``set_speed_up``/``_down``)
  and answers ``MAV_RESULT_ACCEPTED`` — no comparison with WPNAV_SPEED or anything else;
* ``AC_WPNav::set_speed_xy`` (``libraries/AC_WPNav/AC_WPNav.cpp``): ``if (speed_cms >=
  WPNAV_WP_SPEED_MIN)`` (20 cm/s) ``_pos_control.set_max_speed_xy(speed_cms)``: the position
  controller's speed limit becomes the requested speed, **above WPNAV_SPEED too**; WPNAV_SPEED
  is only the speed a GUIDED/AUTO leg starts with (``wp_and_spline_init``). Its documented range
  (``@Range: 20 2000``, cm/s) bounds the parameter, not the command;
* so what really caps the flown speed above WPNAV_SPEED is the airframe: the position
  controller leans at most ANGLE_MAX (default 4500 cdeg) and the speed settles where drag
  balances ``g·tan(lean)``. In SITL the ``+`` frame's drag is linear with a terminal velocity of
  15 m/s (``libraries/SITL/SIM_Multicopter.cpp``: ``frame->init(gross_mass(), 0.51, 15, ...)``;
  ``SIM_Frame.cpp``: air resistance ``-v·g/terminal_velocity``), so the top speed is
  ``15·tan(ANGLE_MAX)`` = **15.0 m/s at 45°** — the 15.03-15.08 m/s the probe measured with
  DO_CHANGE_SPEED 20 and the issue's 15 m/s with 29.2 m/s asked. No parameter states it.

Hence the ArduPilot envelope's ``max_speed_m_s`` is WPNAV_SPEED: the speed the vehicle is set to
fly and flies exactly (4.93-4.96 m/s at WPNAV_SPEED 500 on the SITL). Faster flight needs the
operator's consent (``swarm.vehicle_limits = "set"``): the companion then raises WPNAV_SPEED to
the planned speed within the documented 2000 cm/s and reads it back, and whether the airframe
can fly it shows in flight (issue 17 item 3), not in any parameter.

**PX4** (``src/modules/mc_pos_control/multicopter_position_control_limits_params.c``):
MPC_XY_VEL_MAX, "Maximum horizontal velocity in AUTO mode. If higher speeds are commanded in a
mission they will be capped to this velocity", ``@max 20.0`` m/s; MPC_XY_CRUISE is the default
mission speed. The PX4 envelope's ``max_speed_m_s`` is MPC_XY_VEL_MAX.

Vertical rates and acceleration: WPNAV_SPEED_UP / WPNAV_SPEED_DN (cm/s), WPNAV_ACCEL
(cm/s²); MPC_Z_VEL_MAX_UP / MPC_Z_VEL_MAX_DN (m/s), MPC_ACC_HOR (m/s²). Battery: BATT_CAPACITY
(mAh; 0 = not set), BAT1_CAPACITY (mAh; -1 = not set), BAT1_N_CELLS; the pack's nominal voltage
is cells × :data:`NOMINAL_CELL_V`, the cells from BAT1_N_CELLS or, where no parameter says
(ArduPilot has none), from the voltage telemetry reports (SYS_STATUS ``voltage_battery``) by
:func:`cells_from_voltage`.

Examples
--------
>>> env = envelope_from_params(
...     "ArduPilot",
...     {"WPNAV_SPEED": 500.0, "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0,
...      "WPNAV_ACCEL": 100.0, "ANGLE_MAX": 4500.0, "BATT_CAPACITY": 3300.0},
...     pack_voltage_v=12.587,
... )
>>> env.max_speed_m_s, env.climb_m_s, env.descent_m_s, env.accel_m_s2, env.battery_mah
(5.0, 2.5, 1.5, 1.0, 3300.0)
>>> round(env.battery_v, 2), env.source.split("; ")[1]
(11.4, '3 cells from 12.59 V')
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from companion.core.envelope import Envelope

ARDUPILOT: Final = "ArduPilot"
PX4: Final = "PX4"

PARAMS: Final[dict[str, tuple[str, ...]]] = {
    ARDUPILOT: (
        "WPNAV_SPEED",
        "WPNAV_SPEED_UP",
        "WPNAV_SPEED_DN",
        "WPNAV_ACCEL",
        "ANGLE_MAX",
        "BATT_CAPACITY",
    ),
    PX4: (
        "MPC_XY_VEL_MAX",
        "MPC_XY_CRUISE",
        "MPC_Z_VEL_MAX_UP",
        "MPC_Z_VEL_MAX_DN",
        "MPC_ACC_HOR",
        "BAT1_CAPACITY",
        "BAT1_N_CELLS",
    ),
}
"""What the companion reads on link-up, per autopilot."""

SPEED_LIMIT: Final[dict[str, tuple[str, float, float]]] = {
    ARDUPILOT: ("WPNAV_SPEED", 100.0, 2000.0),
    PX4: ("MPC_XY_VEL_MAX", 1.0, 20.0),
}
"""Per autopilot: the parameter bounding the horizontal speed, its units per m/s, and its
documented maximum in those units (ArduCopter ``AC_WPNav.cpp`` ``@Range: 20 2000`` cm/s; PX4
MPC_XY_VEL_MAX ``@max 20.0`` m/s)."""

NOMINAL_CELL_V: Final = 3.8
"""Nominal voltage of one lithium-polymer (HV) cell: DJI's 4S 15.2 V pack, the mock's curve."""

_CELL_GUESS_V: Final = 3.9
"""Cells are counted as round(V / 3.9): right from 3.5 to 4.2 V per cell up to 4S, and up to
6S from 3.6 V per cell (a pack is not flown below that)."""


def cells_from_voltage(pack_v: float) -> int | None:
    """The cell count a pack voltage implies (``None`` for no plausible pack).

    Examples
    --------
    >>> cells_from_voltage(12.587), cells_from_voltage(16.8), cells_from_voltage(14.2)
    (3, 4, 4)
    >>> cells_from_voltage(0.0) is None
    True
    """
    if not 2.5 <= pack_v <= 60.0:
        return None
    return max(1, round(pack_v / _CELL_GUESS_V))


def _pos(v: float | None, scale: float = 1.0) -> float | None:
    """A bound from a parameter: ``None`` if unset (0 or negative)."""
    return None if v is None or not v > 0.0 else v / scale


def envelope_from_params(
    autopilot: str, values: Mapping[str, float], pack_voltage_v: float | None = None
) -> Envelope:
    """The envelope the parameters ``values`` (as read) state; missing ones stay unknown.

    ``autopilot`` is :data:`ARDUPILOT` or :data:`PX4` (else an empty envelope); the source line
    lists every value used.

    Examples
    --------
    >>> env = envelope_from_params(
    ...     "PX4", {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "BAT1_CAPACITY": -1.0,
    ...             "BAT1_N_CELLS": 4.0})
    >>> env.max_speed_m_s, env.climb_m_s, env.battery_mah, env.battery_v
    (12.0, 3.0, None, 15.2)
    >>> envelope_from_params("Other", {}).known
    False
    """
    names = PARAMS.get(autopilot)
    if names is None:
        return Envelope()
    g = values.get
    shown = " ".join(f"{n}={values[n]:g}" for n in names if n in values)
    source = f"{autopilot} params {shown}" if shown else f"{autopilot} params (none read)"
    cells: float | None
    if autopilot == ARDUPILOT:
        speed, up = _pos(g("WPNAV_SPEED"), 100.0), _pos(g("WPNAV_SPEED_UP"), 100.0)
        dn, acc = _pos(g("WPNAV_SPEED_DN"), 100.0), _pos(g("WPNAV_ACCEL"), 100.0)
        mah = _pos(g("BATT_CAPACITY"))
        cells = None
    else:
        speed = _pos(g("MPC_XY_VEL_MAX"))
        up, dn = _pos(g("MPC_Z_VEL_MAX_UP")), _pos(g("MPC_Z_VEL_MAX_DN"))
        acc = _pos(g("MPC_ACC_HOR"))
        mah = _pos(g("BAT1_CAPACITY"))
        cells = _pos(g("BAT1_N_CELLS"))
    if cells is None and pack_voltage_v is not None:
        counted = cells_from_voltage(pack_voltage_v)
        if counted is not None:
            cells = float(counted)
            source += f"; {counted} cells from {pack_voltage_v:.2f} V"
    volts = None if cells is None else round(cells) * NOMINAL_CELL_V
    return Envelope(speed, up, dn, acc, mah, volts, source)


def speed_limit_setting(autopilot: str, planned_max_m_s: float) -> tuple[str, float] | None:
    """``vehicle_limits = "set"``: the speed parameter and the value (its units) that lets the
    vehicle fly ``planned_max_m_s``, within the parameter's documented maximum.

    Examples
    --------
    >>> speed_limit_setting("ArduPilot", 33.3)  # the paper's 120 km/h, capped at 2000 cm/s
    ('WPNAV_SPEED', 2000.0)
    >>> speed_limit_setting("PX4", 10.0)
    ('MPC_XY_VEL_MAX', 10.0)
    >>> speed_limit_setting("Other", 10.0) is None
    True
    """
    spec = SPEED_LIMIT.get(autopilot)
    if spec is None:
        return None
    name, per_m_s, doc_max = spec
    return name, round(min(planned_max_m_s * per_m_s, doc_max), 2)
