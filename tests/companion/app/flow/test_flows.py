"""Each flight flow's commands: exact params, frames and fallbacks."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pytest

from companion.app.autopilot import AutopilotIdentity
from companion.app.flow import ArduPilotFlow, GenericFlow, Px4Flow, flow_for
from companion.app.flow.px4 import px4_set_mode
from companion.link import commands as cmds
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget, position_target_message
from tests.companion.app._pilot_kit import AP, PX4, identity, version


def _only_commands(acts: Sequence[object]) -> list[CommandSpec]:
    assert all(isinstance(a, CommandSpec) for a in acts)
    return [a for a in acts if isinstance(a, CommandSpec)]


@pytest.mark.parametrize(("autopilot", "cls"), [(3, ArduPilotFlow), (12, Px4Flow), (0, GenericFlow),
                                                (None, GenericFlow), (8, GenericFlow)])  # fmt: skip
def test_flow_for_heartbeat_autopilot(autopilot: int | None, cls: type) -> None:
    assert type(flow_for(autopilot)) is cls


def test_generic_flow_is_the_plain_mavlink_one() -> None:
    f, ident = GenericFlow(), AutopilotIdentity()
    assert f.takeoff(20.0, ident) == [cmds.takeoff(20.0)]
    assert f.goto(40.7, -74.0, 20.0, 10.0, ident) == [
        cmds.change_speed(10.0),
        cmds.reposition(40.7, -74.0, 20.0, speed_m_s=10.0),
    ]
    ident.on_message(version(0), 1)  # no COMMAND_INT: DO_REPOSITION as COMMAND_LONG
    (repo,) = _only_commands(f.goto(40.7, -74.0, 20.0, 10.0, ident, refresh=True))
    assert not repo.use_int
    assert f.land(40.7, -74.0, ident) == [cmds.land(40.7, -74.0)]
    assert not f.refused(repo, cmds.RESULT_UNSUPPORTED)


def test_ardupilot_params_have_no_nan() -> None:
    f, ident = ArduPilotFlow(), identity(AP, "GUIDED")
    acts = [*f.arm(ident), *f.takeoff(30.0, ident), *f.goto(40.7, -74.0, 30.0, 12.0, ident),
            *f.land(40.7, -74.0, ident)]  # fmt: skip
    for spec in _only_commands(acts):
        assert not any(math.isnan(p) for p in spec.params), spec


def test_ardupilot_without_command_int_steers_by_setpoints_from_the_start() -> None:
    f, ident = ArduPilotFlow(), identity(AP, "GUIDED")
    ident.on_message(version(256), 1)  # SET_POSITION_TARGET_GLOBAL_INT only
    acts = f.goto(40.7, -74.0, 30.0, 12.0, ident)
    assert isinstance(acts[-1], PositionTarget) and not f.streams_setpoints


def test_ardupilot_goto_regains_guided_when_the_vehicle_left_it() -> None:
    f, ident = ArduPilotFlow(), identity(AP, "LOITER")
    specs = _only_commands(f.goto(40.7, -74.0, 30.0, 12.0, ident))
    assert [s.command for s in specs] == [176, 178, 192] and specs[0].params[1] == 4.0


def test_px4_takeoff_waits_for_home_and_uses_relative_frame_before_it() -> None:
    f, ident = Px4Flow(), identity(PX4, "AUTO.LOITER", home_amsl_m=None)
    assert f.takeoff(30.0, ident) == []
    (repo,) = _only_commands(f.goto(40.7, -74.0, 30.0, 12.0, ident, refresh=True))
    assert repo.frame == 6 and repo.params[6] == 30.0
    with pytest.raises(ValueError, match="positive"):
        f.takeoff(0.0, ident)


def test_px4_land_refused_uses_auto_land_mode() -> None:
    f, ident = Px4Flow(), identity(PX4, "AUTO.LOITER")
    (land,) = _only_commands(f.land(40.7, -74.0, ident))
    assert math.isnan(land.params[3]) and land.params[4:6] == (40.7, -74.0)
    assert f.refused(land, cmds.RESULT_FAILED)
    assert f.land(40.7, -74.0, ident) == [px4_set_mode("AUTO.LAND")]
    assert not f.refused(land, cmds.RESULT_FAILED)  # already falling back


def test_setpoint_message_is_position_only_in_the_relative_frame() -> None:
    msg = position_target_message(PositionTarget(40.7, -74.0, 30.0), 7, 1, 1234)
    assert (msg.target_system, msg.target_component, msg.time_boot_ms) == (7, 1, 1234)
    assert (msg.coordinate_frame, msg.type_mask) == (6, 0x0DF8)
    assert (msg.lat_int, msg.lon_int, msg.alt) == (407000000, -740000000, 30.0)
    with pytest.raises(ValueError, match="bad position"):
        PositionTarget(91.0, 0.0, 10.0)
