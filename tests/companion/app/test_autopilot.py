"""The autopilot identity fold and its AUTOPILOT_VERSION request."""

from __future__ import annotations

from companion.app.autopilot import (
    CAP_COMMAND_INT,
    CAP_SET_POSITION_TARGET_GLOBAL_INT,
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    AutopilotIdentity,
)
from companion.link import commands as cmds
from companion.mavlink.dialect import mavlink2 as M
from tests.companion.app._pilot_kit import AP, PX4, heartbeat, position, version


def test_heartbeat_names_autopilot_type_and_mode() -> None:
    ident = AutopilotIdentity()
    assert ident.on_message(heartbeat(AP, "GUIDED"), 1)
    assert (ident.autopilot, ident.mav_type, ident.custom_mode, ident.mode) == (AP, 2, 4, "GUIDED")
    ident.on_message(heartbeat(PX4, "AUTO.TAKEOFF"), 1)
    assert ident.mode == "AUTO.TAKEOFF" and ident.changes == 1


def test_other_components_and_ground_stations_are_ignored() -> None:
    ident = AutopilotIdentity()
    gcs = M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    assert not ident.on_message(gcs, 1)
    assert not ident.on_message(heartbeat(AP, "GUIDED"), 191)
    assert not ident.known


def test_version_capabilities_and_home_amsl() -> None:
    ident = AutopilotIdentity()
    assert ident.has_capability(CAP_COMMAND_INT) is None
    ident.on_message(version(CAP_SET_POSITION_TARGET_GLOBAL_INT), 1)
    assert ident.has_capability(CAP_COMMAND_INT) is False
    assert ident.has_capability(CAP_SET_POSITION_TARGET_GLOBAL_INT) is True
    assert ident.flight_sw_version == 0x04000000
    ident.on_message(position(40.7, -74.0, 25.0, home_amsl_m=12.5), 1)
    assert ident.home_amsl_m == 12.5


def test_version_asked_once_per_link_up_after_a_heartbeat() -> None:
    ident = AutopilotIdentity()
    assert ident.requests() == []  # nobody to ask yet
    ident.on_message(heartbeat(AP, "STABILIZE"), 1)
    (req,) = ident.requests()
    assert req.command == cmds.MAV_CMD_REQUEST_MESSAGE and req.params[0] == 148.0
    assert ident.requests() == []
    ident.on_message(version(0xFBEF), 1)
    ident.link_up()
    assert [r.params[0] for r in ident.requests()] == [148.0]
    assert ident.version_requests == 2


def test_request_message_unsupported_falls_back_to_520_once() -> None:
    ident = AutopilotIdentity()
    ident.on_message(heartbeat(AP, "STABILIZE"), 1)
    (req,) = ident.requests()
    assert ident.command_failed(req, cmds.RESULT_DENIED) == []  # only UNSUPPORTED falls back
    ident.link_up()
    (req,) = ident.requests()
    (old,) = ident.command_failed(req, cmds.RESULT_UNSUPPORTED)
    assert old.command == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES == 520
    assert old.params == (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert ident.command_failed(req, cmds.RESULT_UNSUPPORTED) == []  # asked already
