"""Who the vehicle's autopilot is: the identity fold the flight flow is chosen from (pure).

:class:`AutopilotIdentity` folds the autopilot's (component 1) messages:

* HEARTBEAT: ``autopilot`` (MAV_AUTOPILOT: 3 ArduPilot, 12 PX4), ``mav_type``, ``custom_mode``
  and the mode's name (:func:`companion.mavlink.modes.mode_name`);
* AUTOPILOT_VERSION: ``capabilities`` (MAV_PROTOCOL_CAPABILITY bits) and the flight software
  version;
* GLOBAL_POSITION_INT: the home altitude above mean sea level (``alt - relative_alt``), which
  the PX4 flow needs for its AMSL altitudes.

It also asks for AUTOPILOT_VERSION once per link-up (:meth:`link_up`, then :meth:`requests`
once a HEARTBEAT has named the autopilot): MAV_CMD_REQUEST_MESSAGE (512) with param1 = 148,
and MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520) with param1 = 1 when the vehicle answers
UNSUPPORTED (older ArduPilot; MAVLink common.xml marks 520 deprecated in favour of 512).
Unused params are 0 (MAVSDK ``MavlinkCommandSender::maybe_reserved`` sends 0 to ArduPilot).

Examples
--------
>>> ident = AutopilotIdentity()
>>> ident.known, ident.has_capability(8)
(False, None)
"""

from __future__ import annotations

from typing import Any, Final

from companion.link.commands import (
    RESULT_UNSUPPORTED,
    CommandSpec,
    request_message,
)
from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2

__all__ = [
    "CAP_COMMAND_INT",
    "CAP_SET_POSITION_TARGET_GLOBAL_INT",
    "MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES",
    "AutopilotIdentity",
]

M = mavlink2
CAP_COMMAND_INT: Final = 8
"""MAV_PROTOCOL_CAPABILITY_COMMAND_INT."""
CAP_SET_POSITION_TARGET_GLOBAL_INT: Final = 256
"""MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT."""
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: Final = 520
MAV_CMD_REQUEST_MESSAGE: Final = 512
MSG_ID_AUTOPILOT_VERSION: Final = 148


def request_capabilities() -> CommandSpec:
    """MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520), param1 = 1 (request), others 0."""
    return CommandSpec(MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


class AutopilotIdentity:
    """The vehicle's autopilot as its messages describe it (only component 1)."""

    def __init__(self) -> None:
        self.autopilot: int | None = None
        """MAV_AUTOPILOT of the latest autopilot HEARTBEAT (None before the first)."""
        self.mav_type: int | None = None
        self.base_mode = 0
        self.custom_mode: int | None = None
        self.mode: str | None = None
        """The flight mode's name (``GUIDED``, ``AUTO.LOITER``), None before a HEARTBEAT."""
        self.capabilities: int | None = None
        """AUTOPILOT_VERSION.capabilities (None until it arrives)."""
        self.flight_sw_version: int | None = None
        self.home_amsl_m: float | None = None
        """Home altitude above mean sea level (GLOBAL_POSITION_INT ``alt - relative_alt``)."""
        self.changes = 0
        """How often ``autopilot`` changed (a flow chosen earlier is stale when this moves)."""
        self._asked: int | None = None
        """The command id of the version request made on this link-up (None: not yet)."""
        self._wanted = True
        self.version_requests = 0

    @property
    def known(self) -> bool:
        """A HEARTBEAT has named the autopilot."""
        return self.autopilot is not None

    def has_capability(self, bit: int) -> bool | None:
        """Whether AUTOPILOT_VERSION claims ``bit`` (None: not known yet)."""
        if self.capabilities is None:
            return None
        return bool(self.capabilities & bit)

    # ------------------------------------------------------------------ fold
    def on_message(self, m: Any, compid: int) -> bool:
        """Fold one message in; True if it was used."""
        if compid != 1:
            return False
        t = m.get_type()
        if t == "HEARTBEAT":
            if m.type == M.MAV_TYPE_GCS or m.autopilot == M.MAV_AUTOPILOT_INVALID:
                return False
            hb = decode.heartbeat(m)
            if self.autopilot is not None and hb.autopilot != self.autopilot:
                self.changes += 1
                self.capabilities = None
                self._wanted = True
                self._asked = None
            self.autopilot = hb.autopilot
            self.mav_type = hb.mav_type
            self.base_mode = hb.base_mode
            self.custom_mode = hb.custom_mode
            self.mode = hb.mode
            return True
        if t == "AUTOPILOT_VERSION":
            self.capabilities = int(m.capabilities)
            self.flight_sw_version = int(m.flight_sw_version)
            self._wanted = False
            return True
        if t == "GLOBAL_POSITION_INT":
            self.home_amsl_m = (int(m.alt) - int(m.relative_alt)) / 1000.0
            return True
        return False

    # ------------------------------------------------------------------ version request
    def link_up(self) -> None:
        """The link (re)started: ask for AUTOPILOT_VERSION again."""
        self._wanted = True
        self._asked = None

    def requests(self) -> list[CommandSpec]:
        """Commands to send now (the AUTOPILOT_VERSION request, once per link-up)."""
        if not self._wanted or self._asked is not None or not self.known:
            return []
        self._asked = MAV_CMD_REQUEST_MESSAGE
        self.version_requests += 1
        return [request_message(MSG_ID_AUTOPILOT_VERSION)]

    def command_failed(self, spec: CommandSpec, result: int | None) -> list[CommandSpec]:
        """A command finally failed; returns the fallback request to send, if any.

        REQUEST_MESSAGE(AUTOPILOT_VERSION) answered UNSUPPORTED -> REQUEST_AUTOPILOT_CAPABILITIES.
        """
        if (
            spec.command == MAV_CMD_REQUEST_MESSAGE
            and int(spec.params[0]) == MSG_ID_AUTOPILOT_VERSION
            and result == RESULT_UNSUPPORTED
            and self._wanted
            and self._asked == MAV_CMD_REQUEST_MESSAGE
        ):
            self._asked = MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
            self.version_requests += 1
            return [request_capabilities()]
        return []
