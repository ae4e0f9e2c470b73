"""The pilot through each flight flow, against scripted autopilot answers."""

from __future__ import annotations

import itertools
import math

from companion.app.pilot import Pilot, Stage
from companion.app.vehicle import VehicleView
from companion.link import commands as cmds
from companion.link.setpoints import PositionTarget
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
)

ARM = cmds.arm()


def _arm_pilot(autopilot: int, mode: str) -> tuple[Pilot, VehicleView]:
    ident = identity(autopilot, mode)
    pilot = Pilot(NET, cruise_alt_m=30.0, identity=ident)
    v = ground_view()
    pilot.start_leg(LEG, 0.0, v)
    return pilot, v


def test_flow_follows_the_heartbeat_and_changes_with_it() -> None:
    ident = identity(AP, "STABILIZE")
    pilot = Pilot(NET, identity=ident)
    assert pilot.flow.name == "ardupilot"
    ident.on_message(heartbeat(PX4, "AUTO.LOITER"), 1)
    pilot.step(ground_view(), 0.0, 0.0)
    assert pilot.flow.name == "px4" and "flight flow: px4" in pilot.log
    assert Pilot(NET).flow.name == "generic"  # nothing heard yet


def test_arm_refused_is_retried_after_1_2_4_8_8_s_and_the_refusal_kept() -> None:
    ident = identity(AP, "GUIDED")
    pilot = Pilot(NET, identity=ident)
    v = ground_view()
    pilot.start_leg(LEG, 0.0, v)
    sent_at: list[float] = []
    t = 0.0
    while t < 40.0:
        acts = pilot.step(v, t, t)
        if any(a == ARM for a in commands(acts)):
            sent_at.append(t)
            pilot.command_failed(ARM, cmds.RESULT_FAILED, t + 0.05)  # "PreArm: Need 3D Fix"
        t = round(t + 0.1, 1)
    gaps = [round(b - a, 1) for a, b in itertools.pairwise(sent_at)]
    assert gaps[:5] == [1.1, 2.1, 4.1, 8.1, 8.1]
    ref = pilot.last_refusal
    assert ref is not None and ref.result_name == "FAILED" and ref.retry_in_s == 8.0
    assert pilot.arm_refusals == len(sent_at)
    v.armed = True
    assert names(pilot.step(v, 41.0, 41.0)) == ["NAV_TAKEOFF"]
    assert pilot.arm_backoff.streak == 0 and pilot.last_refusal is ref  # kept for the core


def test_arm_timeout_is_resent_at_once_not_backed_off() -> None:
    pilot, v = _arm_pilot(AP, "GUIDED")
    assert names(pilot.step(v, 0.0, 0.0)) == ["COMPONENT_ARM_DISARM"]
    pilot.command_failed(ARM, None, 2.0)
    assert names(pilot.step(v, 2.1, 2.1)) == ["COMPONENT_ARM_DISARM"]
    assert pilot.last_refusal is None


def test_ardupilot_takeoff_waits_for_guided_then_flies_and_lands() -> None:
    pilot, v = _arm_pilot(AP, "STABILIZE")
    ident = pilot.identity
    assert names(pilot.step(v, 0.0, 0.0)) == ["DO_SET_MODE"]  # GUIDED first, confirmed
    assert pilot.step(v, 0.6, 0.6) == []
    set_mode_of(ident, "GUIDED")
    assert names(pilot.step(v, 0.65, 0.65)) == ["COMPONENT_ARM_DISARM"]  # at once
    v.armed = True
    set_mode_of(ident, "STABILIZE")  # the mode change reverted (seen on ArduCopter 4.0)
    assert names(pilot.step(v, 0.66, 0.66)) == ["DO_SET_MODE"]
    set_mode_of(ident, "GUIDED")
    acts = commands(pilot.step(v, 0.7, 0.7))
    assert [a.command for a in acts] == [cmds.MAV_CMD_NAV_TAKEOFF]
    assert acts[0].params == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 30.0)
    fly_to_cruise(pilot, v, 29.0)
    acts = commands(pilot.step(v, 5.0, 5.0))
    assert [a.command for a in acts] == [cmds.MAV_CMD_DO_CHANGE_SPEED, cmds.MAV_CMD_DO_REPOSITION]
    assert not any(math.isnan(p) for a in acts for p in a.params)


def test_ardupilot_reposition_unsupported_falls_back_to_setpoints_for_good() -> None:
    pilot, v = _arm_pilot(AP, "GUIDED")
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    acts = commands(pilot.step(v, 5.0, 5.0))
    repo = acts[1]
    pilot.command_failed(repo, cmds.RESULT_UNSUPPORTED, 5.1)
    acts2 = pilot.step(v, 5.2, 5.2)
    assert names(acts2) == ["DO_CHANGE_SPEED", "SET_POSITION_TARGET_GLOBAL_INT"]
    sp = acts2[1]
    n18 = NET.node(18)
    assert isinstance(sp, PositionTarget)
    assert (sp.lat_deg, sp.lon_deg, sp.alt_m, sp.frame) == (n18.lat_deg, n18.lon_deg, 30.0, 6)
    v.groundspeed_m_s = 20.0  # flying: only the periodic re-send
    assert pilot.step(v, 5.7, 5.7) == []
    assert names(pilot.step(v, 6.2, 6.2)) == ["SET_POSITION_TARGET_GLOBAL_INT"]
    # the next leg still uses setpoints (remembered for the link's life)
    assert pilot.flow.streams_setpoints


def test_ardupilot_land_refused_falls_back_to_land_mode() -> None:
    pilot, v = _arm_pilot(AP, "GUIDED")
    v.armed = True
    pilot.step(v, 0.0, 0.0)
    fly_to_cruise(pilot, v, 30.0)
    pilot.step(v, 5.0, 5.0)
    n18 = NET.node(18)
    v.lat_deg, v.lon_deg, v.groundspeed_m_s = n18.lat_deg, n18.lon_deg, 0.1
    acts = commands(pilot.step(v, 60.0, 60.0))
    assert stage(pilot) is Stage.LAND and [a.command for a in acts] == [cmds.MAV_CMD_NAV_LAND]
    assert acts[0].params == (0.0, 0.0, 0.0, 0.0, n18.lat_deg, n18.lon_deg, 0.0)
    pilot.command_failed(acts[0], cmds.RESULT_DENIED, 60.1)
    acts = commands(pilot.step(v, 60.2, 60.2))
    assert [(a.command, a.params[:2]) for a in acts] == [(176, (1.0, 9.0))]


def test_px4_flies_takeoff_reposition_land_with_amsl_altitudes() -> None:
    pilot, v = _arm_pilot(PX4, "AUTO.LOITER")
    assert names(pilot.step(v, 0.0, 0.0)) == ["COMPONENT_ARM_DISARM"]
    v.armed = True
    (take,) = commands(pilot.step(v, 0.5, 0.5))
    assert take.command == cmds.MAV_CMD_NAV_TAKEOFF and take.params[6] == 40.0  # 10 m + 30 m
    assert all(math.isnan(p) for p in take.params[:6])
    fly_to_cruise(pilot, v, 30.0)
    speed, repo = commands(pilot.step(v, 5.0, 5.0))
    assert speed.command == cmds.MAV_CMD_DO_CHANGE_SPEED
    assert repo.use_int and repo.frame == 5 and repo.params[6] == 40.0 and repo.params[1] == 1.0


def test_failures_of_commands_the_pilot_did_not_send_are_ignored() -> None:
    pilot, v = _arm_pilot(AP, "GUIDED")
    pilot.step(v, 0.0, 0.0)
    pilot.command_failed(cmds.request_message(148), cmds.RESULT_UNSUPPORTED, 0.1)
    assert pilot.step(v, 0.2, 0.2) == []
