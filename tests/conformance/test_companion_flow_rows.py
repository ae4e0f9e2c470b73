"""Conformance, companion side: what the pure flight flows send for each documented behaviour.

Every test drives :class:`~companion.app.pilot.Pilot` (or a flow) with scripted autopilot
answers and asserts the exact commands, params, frames and order (sources in
:mod:`tests.conformance.rows` and the flows' docstrings).
"""

from __future__ import annotations

import math

from companion.app.autopilot import AutopilotIdentity
from companion.app.flow import Px4Flow
from companion.app.flow.px4 import px4_set_mode
from companion.app.pilot import Pilot, Stage
from companion.app.vehicle import VehicleView
from companion.link import commands as cmds
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget
from companion.mavlink.modes import mode_name
from tests.companion.app._pilot_kit import (
    AP,
    LEG,
    NET,
    PX4,
    commands,
    fly_to_cruise,
    ground_view,
    heartbeat,
    identity,
    names,
    set_mode_of,
    stage,
    version,
)
from tests.conformance.rows import covers

NAN_OK = math.isnan
N18 = NET.node(18)


def _pilot(autopilot: int, mode: str) -> tuple[Pilot, VehicleView]:
    pilot = Pilot(NET, cruise_alt_m=30.0, identity=identity(autopilot, mode))
    v = ground_view()
    pilot.start_leg(LEG, 0.0, v)
    return pilot, v


def _airborne_ardupilot() -> tuple[Pilot, VehicleView]:
    pilot, v = _pilot(AP, "GUIDED")
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    return pilot, v


def _at_pad(pilot: Pilot, v: VehicleView, t: float) -> list[CommandSpec]:
    v.lat_deg, v.lon_deg, v.groundspeed_m_s = N18.lat_deg, N18.lon_deg, 0.1
    acts = commands(pilot.step(v, t, t))
    assert stage(pilot) is Stage.LAND
    return acts


@covers("AP_TAKEOFF_GUIDED_ONLY", "companion")
def test_ardupilot_sets_guided_before_arm_and_takeoff() -> None:
    pilot, v = _pilot(AP, "STABILIZE")
    acts = commands(pilot.step(v, 0.0, 0.0))
    assert [(a.command, a.params) for a in acts] == [(176, (1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0))]
    assert pilot.step(v, 0.2, 0.2) == []  # no ARM before the HEARTBEAT says GUIDED
    set_mode_of(pilot.identity, "GUIDED")
    acts = commands(pilot.step(v, 0.3, 0.3))
    assert [(a.command, a.params) for a in acts] == [(400, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))]
    v.armed = True
    set_mode_of(pilot.identity, "STABILIZE")  # reverted: GUIDED again, no takeoff
    assert names(pilot.step(v, 0.4, 0.4)) == ["DO_SET_MODE"]
    set_mode_of(pilot.identity, "GUIDED")
    assert names(pilot.step(v, 0.5, 0.5)) == ["NAV_TAKEOFF"]


@covers("AP_ZERO_UNUSED_PARAMS", "companion")
def test_ardupilot_commands_carry_zero_not_nan() -> None:
    pilot, v = _pilot(AP, "GUIDED")
    sent = commands(pilot.step(v, 0.0, 0.0))
    v.armed = True
    (take,) = commands(pilot.step(v, 0.5, 0.5))
    assert (take.command, take.params, take.use_int) == (22, (0.0,) * 6 + (30.0,), False)
    fly_to_cruise(pilot, v, 30.0)
    sent += [take, *commands(pilot.step(v, 5.0, 5.0)), *_at_pad(pilot, v, 60.0)]
    assert [s.command for s in sent] == [400, 22, 178, 192, 21]
    for spec in sent:
        assert not any(math.isnan(p) for p in spec.params), spec.name


@covers("AP_REPOSITION_FALLBACK", "companion")
def test_ardupilot_reposition_unsupported_becomes_position_targets_and_stays() -> None:
    pilot, v = _airborne_ardupilot()
    _speed, repo = commands(pilot.step(v, 5.0, 5.0))
    assert (repo.command, repo.use_int, repo.frame) == (192, True, 6)
    assert repo.params == (20.0, 1.0, 0.0, 0.0, N18.lat_deg, N18.lon_deg, 30.0)
    pilot.command_failed(repo, cmds.RESULT_UNSUPPORTED, 5.1)
    acts = pilot.step(v, 5.2, 5.2)
    assert names(acts) == ["DO_CHANGE_SPEED", "SET_POSITION_TARGET_GLOBAL_INT"]
    assert acts[1] == PositionTarget(N18.lat_deg, N18.lon_deg, 30.0, frame=6, type_mask=0x0DF8)
    v.groundspeed_m_s = 15.0
    resent = [t for t in (5.6, 6.0, 6.3, 7.0, 7.4) if pilot.step(v, t, t)]
    assert resent == [6.3, 7.4]  # re-sent every second of wall time, never DO_REPOSITION again
    pilot.start_leg(LEG, 100.0, v)  # a later leg (mid-air resume): still setpoints
    assert names(pilot.step(v, 101.0, 101.0))[-1] == "SET_POSITION_TARGET_GLOBAL_INT"


@covers("AP_CHANGE_SPEED", "companion")
def test_ardupilot_change_speed_is_ground_speed_in_m_s_with_throttle_unchanged() -> None:
    pilot, v = _airborne_ardupilot()
    speed, _ = commands(pilot.step(v, 5.0, 5.0))
    assert (speed.command, speed.params) == (178, (1.0, 20.0, -1.0, 0.0, 0.0, 0.0, 0.0))


@covers("AP_LAND", "companion")
def test_ardupilot_lands_by_nav_land_at_the_pad_or_land_mode() -> None:
    pilot, v = _airborne_ardupilot()
    pilot.step(v, 5.0, 5.0)
    (land,) = _at_pad(pilot, v, 60.0)
    assert (land.command, land.params, land.use_int) == (
        21,
        (0.0, 0.0, 0.0, 0.0, N18.lat_deg, N18.lon_deg, 0.0),
        False,
    )
    pilot.command_failed(land, cmds.RESULT_FAILED, 60.1)
    (mode,) = commands(pilot.step(v, 60.2, 60.2))
    assert (mode.command, mode.params) == (176, (1.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    set_mode_of(pilot.identity, "LAND")
    v.climb_m_s = 0.0
    assert pilot.step(v, 63.0, 63.0) == []  # in LAND mode already: nothing more to ask


@covers("PX4_TAKEOFF", "companion")
def test_px4_takeoff_is_nav_takeoff_with_amsl_altitude() -> None:
    pilot, v = _pilot(PX4, "AUTO.LOITER")
    assert names(pilot.step(v, 0.0, 0.0)) == ["COMPONENT_ARM_DISARM"]  # no mode change first
    v.armed = True
    (take,) = commands(pilot.step(v, 0.5, 0.5))
    assert take.command == 22 and not take.use_int
    assert all(NAN_OK(p) for p in take.params[:6]) and take.params[6] == 10.0 + 30.0
    set_mode_of(pilot.identity, "AUTO.TAKEOFF")
    assert pilot.step(v, 1.0, 1.0) == []  # taking off: not re-sent
    fly_to_cruise(pilot, v, 29.0)
    assert names(pilot.step(v, 9.0, 9.0)) == ["DO_CHANGE_SPEED", "DO_REPOSITION"]


@covers("PX4_REPOSITION_HOLD", "companion")
def test_px4_goto_is_do_reposition_global_int_amsl_switching_to_hold() -> None:
    pilot, v = _pilot(PX4, "AUTO.LOITER")
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    speed, repo = commands(pilot.step(v, 5.0, 5.0))
    assert (speed.command, speed.params[:3]) == (178, (1.0, 20.0, -1.0))
    assert (repo.command, repo.use_int, repo.frame) == (192, True, 5)  # MAV_FRAME_GLOBAL_INT
    p = repo.params
    assert (p[0], p[1], p[4], p[5], p[6]) == (20.0, 1.0, N18.lat_deg, N18.lon_deg, 40.0)
    assert NAN_OK(p[2]) and NAN_OK(p[3])  # yaw: keep
    assert repo.int_xy() == (round(N18.lat_deg * 1e7), round(N18.lon_deg * 1e7))


@covers("PX4_LAND", "companion")
def test_px4_lands_by_nav_land_at_the_pad() -> None:
    pilot, v = _pilot(PX4, "AUTO.LOITER")
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    pilot.step(v, 5.0, 5.0)
    (land,) = _at_pad(pilot, v, 60.0)
    assert land.command == 21 and land.params[4:6] == (N18.lat_deg, N18.lon_deg)
    assert NAN_OK(land.params[3]) and NAN_OK(land.params[6])
    pilot.command_failed(land, cmds.RESULT_DENIED, 60.1)
    assert commands(pilot.step(v, 60.2, 60.2)) == [px4_set_mode("AUTO.LAND")]


@covers("PX4_MODE_ENCODING", "companion")
def test_px4_set_mode_is_main_and_sub_mode() -> None:
    spec = px4_set_mode("AUTO.LAND")
    assert spec.command == 176 and spec.params[:3] == (1.0, 4.0, 6.0)
    assert px4_set_mode("AUTO.LOITER").params[:3] == (1.0, 4.0, 3.0)
    assert px4_set_mode("POSCTL").params[:3] == (1.0, 3.0, 0.0)
    # the same encoding decodes the HEARTBEAT: custom_mode = main << 16 | sub << 24
    assert mode_name(PX4, 2, 1, (4 << 16) | (6 << 24)) == "AUTO.LAND"
    assert Px4Flow().land(1.0, 2.0, identity(PX4, "AUTO.LOITER"))[0] != spec


@covers("FLOW_FROM_HEARTBEAT", "companion")
def test_flow_follows_heartbeat_autopilot_refined_by_capabilities() -> None:
    ident = AutopilotIdentity()
    pilot = Pilot(NET, cruise_alt_m=30.0, identity=ident)
    assert pilot.flow.name == "generic"
    ident.on_message(heartbeat(AP, "GUIDED"), 1)
    v = ground_view()
    pilot.step(v, 0.0, 0.0)
    assert pilot.flow.name == "ardupilot"
    (ask,) = ident.requests()  # AUTOPILOT_VERSION asked once the autopilot is known
    assert (ask.command, ask.params[0]) == (512, 148.0)
    ident.on_message(version(256), 1)  # SET_POSITION_TARGET_GLOBAL_INT, no COMMAND_INT
    pilot.start_leg(LEG, 0.0, v)
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    assert names(pilot.step(v, 5.0, 5.0)) == ["DO_CHANGE_SPEED", "SET_POSITION_TARGET_GLOBAL_INT"]
    ident.on_message(heartbeat(PX4, "AUTO.LOITER"), 1)  # another autopilot on the link
    pilot.step(v, 6.0, 6.0)
    assert pilot.flow.name == "px4" and ident.capabilities is None


@covers("PREARM_NEED_3D_FIX", "companion")
def test_arm_refused_before_3d_fix_is_retried_with_back_off() -> None:
    pilot, v = _pilot(AP, "GUIDED")
    arm = cmds.arm()
    sent: list[float] = []
    t = 0.0
    while t < 20.0:  # the autopilot refuses ARM for 14 s ("PreArm: Need 3D Fix")
        if arm in commands(pilot.step(v, t, t)):
            sent.append(t)
            if t < 14.0:
                pilot.command_failed(arm, cmds.RESULT_FAILED, t)
            else:
                v.armed = True
        t = round(t + 0.1, 1)
    assert sent == [0.0, 1.0, 3.0, 7.0, 15.0]  # 1, 2, 4, 8 s apart
    ref = pilot.last_refusal
    assert ref is not None and (ref.result, ref.at_s, ref.attempt) == (4, 7.0, 4)
    assert pilot.arm_refusals == 4 and stage(pilot) is Stage.TAKEOFF
