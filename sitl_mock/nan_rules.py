"""Where a command parameter may be NaN, per autopilot (strict mock only).

ArduPilot does not define NaN for COMMAND_LONG parameters: it reads every param as a number
(ArduCopter 4.0 ``GCS_MAVLINK_Copter::handle_command_long_packet``), and a NaN in
NAV_TAKEOFF's params 4-6 aborted a real ArduCopter 4.0 SITL with a floating-point exception;
MAVSDK (``MavlinkCommandSender``) sends 0 in unused params to ArduPilot. The strict mock
answers any NaN in an ArduPilot COMMAND_LONG with MAV_RESULT_DENIED and counts it as malformed.

COMMAND_INT on ArduPilot (``GCS_MAVLINK::handle_command_int_packet`` and
``GCS_MAVLINK_Copter::handle_command_int_do_reposition``): x / y are integers (never NaN);
``z`` is always read as an altitude and must be finite; of the float params, DO_REPOSITION's
param1 (speed, ignored by Copter) and param4 (yaw, NaN = keep the heading in the MAVLink spec,
ignored by Copter 4.0) may be NaN, and any other NaN is DENIED and counted.

PX4 defines NaN as "unchanged / use the default" in the MAVLink spec's sense for, e.g.,
NAV_TAKEOFF yaw / lat / lon / altitude, DO_REPOSITION speed / yaw / lat / lon / altitude,
NAV_LAND yaw / lat / lon (PX4 ``Navigator::run``, ``Commander::handle_command``); the mock
accepts NaN wherever PX4 does not read the param as a plain number, so PX4 is not checked here.

Examples
--------
>>> nan = float("nan")
>>> bad_nan_param(True, None, 22, (0.0, 0.0, 0.0, nan, nan, nan, 10.0))
4
>>> bad_nan_param(True, 6, 192, (-1.0, 1.0, 0.0, nan, 0.0, 0.0, 20.0)) is None
True
>>> bad_nan_param(False, None, 22, (0.0, 0.0, 0.0, nan, nan, nan, 10.0)) is None
True
"""

from __future__ import annotations

import math

from sitl_mock.common import M

AP_INT_NAN_OK: dict[int, frozenset[int]] = {
    M.MAV_CMD_DO_REPOSITION: frozenset({1, 4}),
}
"""ArduPilot COMMAND_INT float params (1-based) that may be NaN, per command."""


def bad_nan_param(
    ardupilot: bool, frame: int | None, command: int, params: tuple[float, ...]
) -> int | None:
    """The first (1-based) param holding a NaN the stack does not define, or None.

    Parameters
    ----------
    ardupilot
        The imitated stack is ArduPilot (PX4 is not checked).
    frame
        ``None`` for COMMAND_LONG, the frame of a COMMAND_INT.
    command
        The MAV_CMD.
    params
        The seven params (for COMMAND_INT, x and y as floats of their integers).
    """
    if not ardupilot:
        return None
    allowed = frozenset() if frame is None else AP_INT_NAN_OK.get(command, frozenset())
    for i, p in enumerate(params, start=1):
        if math.isnan(p) and i not in allowed:
            return i
    return None
