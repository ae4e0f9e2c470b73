"""Pure parts of the companion app: plan/status messages, the pilot's command sequence, the
online soft-failure confirmation from energy, and the leader's mission logic."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.app.flow import Action
from companion.app.mission import MissionLeader
from companion.app.pilot import Pilot, Stage
from companion.app.protocol import (
    Plan,
    PlannedLeg,
    ProtocolError,
    Status,
    decode_plan,
    decode_status,
    encode_plan,
    encode_status,
)
from companion.app.vehicle import EnergyWatch, VehicleView
from companion.core.compose import Degradation, make_composer
from companion.core.energy import PAPER_PROFILE, power_w
from companion.core.forecast import FailureForecast
from companion.core.model import DeliveryWindow, Request
from companion.core.sim import FailureScenario, ScenarioPredictor, run_mission
from companion.core.skyway import default_network
from companion.link.commands import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_REPOSITION,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
    CommandSpec,
)
from companion.mavlink.dialect import mavlink2

M = mavlink2
NET = default_network()
REQ = Request(1, 0, 63, (0.3, 0.5, 0.4), DeliveryWindow(200.0, 400.0))


def _forecasting(f: FailureForecast) -> Status:
    """A landed, charged drone whose status carries forecast ``f``."""
    return Status(f.drone_id, 0, "landed", 100.0, True, f.made_at_vehicle_s, None, f)


def test_status_and_plan_round_trip_exactly() -> None:
    f = FailureForecast(3, 12.0, 1.75, 111.5)
    s = Status(3, 1, "cruise", 55.0, False, 123.25, (100.5, 1.8), f, False, True, None)
    assert decode_status(encode_status(s)) == s
    leader = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                           REQ, (1, 2, 3))  # fmt: skip
    plan = leader.next_plan(leader.initial_plan(1), 1, {}, 50.0)
    back = decode_plan(encode_plan(plan))
    assert back == plan  # floats survive JSON exactly, so a new leader continues identically
    assert len(encode_plan(plan)) < 4000
    for bad in (b"", b"{", b'{"drone_id": 1}', b"[1,2]", b'{"legs": 3}'):
        with pytest.raises(ProtocolError):
            decode_status(bad)
        with pytest.raises(ProtocolError):
            decode_plan(bad)


def test_status_forecast_is_checked_and_old_bodies_still_decode() -> None:
    import json

    good = encode_status(Status(3, 0, "cruise", 80.0, False, 10.0, None, None))
    d = json.loads(good)
    d["prediction"] = [12.0, 30.0]  # an older companion's unused field: ignored
    assert decode_status(json.dumps(d).encode()).forecast is None
    for bad in (
        {"drone_id": 2, "ttf_s": 5.0, "multiplier": 1.5, "made_at_vehicle_s": 9.0},  # not mine
        {"drone_id": 3, "ttf_s": 5.0, "multiplier": 0.5, "made_at_vehicle_s": 9.0},
        {"drone_id": 3, "ttf_s": -5.0, "multiplier": 1.5, "made_at_vehicle_s": 9.0},
        {"drone_id": 3, "ttf_s": None, "multiplier": 1.5, "made_at_vehicle_s": 9.0},  # was inf
        {"drone_id": 3, "ttf_s": 5.0},
        [5.0, 1.5],
    ):
        d["forecast"] = bad
        with pytest.raises(ProtocolError):
            decode_status(json.dumps(d).encode())
    leader = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                           REQ, (1, 2, 3))  # fmt: skip
    p = json.loads(encode_plan(leader.next_plan(leader.initial_plan(1), 1, {}, 50.0)))
    p["legs"][0]["forecasts"] = [None, [10.0, 0.3], None]  # a multiplier below 1
    with pytest.raises(ProtocolError):
        decode_plan(json.dumps(p).encode())


def test_leader_makes_the_same_legs_as_the_simulator() -> None:
    true = (None, Degradation(30.0, 1.6), None)
    composer = make_composer("heuristic", NET, PAPER_PROFILE)
    predictor = ScenarioPredictor(PAPER_PROFILE, FailureScenario(true, true))
    offline = run_mission(composer, NET, PAPER_PROFILE, REQ, predictor, true)
    t0 = 70.0
    leader = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                           REQ, (1, 2, 3), oracle=True,
                           truth_vehicle=(None, (30.0 + t0, 1.6), None))  # fmt: skip
    plan = leader.initial_plan(1)
    while not plan.done:
        plan = decode_plan(encode_plan(plan))  # every leg through the wire format
        plan = leader.next_plan(plan, 1, {}, t0)
    assert [lg.path for lg in plan.legs] == [lg.path for lg in offline.legs]
    assert [lg.decision for lg in plan.legs] == [lg.decision.value for lg in offline.legs]
    assert plan.state_time_s == offline.delivery_s


def test_model_mode_confirmed_failure_is_used_and_unfulfilled_prediction_withdrawn() -> None:
    leader = MissionLeader(NET, PAPER_PROFILE, make_composer("heuristic", NET, PAPER_PROFILE),
                           REQ, (1, 2, 3), horizon_s=500.0)  # fmt: skip
    t0 = 10.0
    model = {1: _forecasting(FailureForecast(1, 20.0, 1.5, t0))}
    plan = leader.next_plan(leader.initial_plan(1), 1, model, t0)
    assert plan.legs[0].forecasts[0] == (20.0, 1.5)  # acted upon (within the horizon), as made
    assert plan.legs[0].forecasts[1] is None
    # drone 2's failure was confirmed from energy during leg 1; drone 1's did not happen
    st2 = Status(2, 1, "landed", 40.0, True, 200.0, (t0 + 50.0, 1.7))
    plan2 = leader.next_plan(plan, 1, {**model, 2: st2}, t0 + 300.0)
    leg2 = plan2.legs[1]
    assert leg2.forecasts[1] is not None and leg2.forecasts[1] == (0.0, 1.7)
    assert leg2.forecasts[0] is None
    assert any("drone 1" in c and "withdrawn" in c for c in leg2.corrections)


def _view(**kw: float) -> VehicleView:
    v = VehicleView()
    v.vehicle_s = 0.0
    v.lat_deg, v.lon_deg = NET.node(0).lat_deg, NET.node(0).lon_deg
    v.landed_state = M.MAV_LANDED_STATE_ON_GROUND
    for k, val in kw.items():
        setattr(v, k, val)
    return v


def _specs(acts: list[Action]) -> list[CommandSpec]:
    """The pilot's actions, all commands in the generic flow."""
    assert all(isinstance(a, CommandSpec) for a in acts)
    return [a for a in acts if isinstance(a, CommandSpec)]


def _stage(p: Pilot) -> Stage:
    return p.stage  # (defeats mypy's narrowing across steps)


def test_pilot_flies_a_leg_with_standard_commands() -> None:
    leg = PlannedLeg(0, (0, 18, 118), ((50.0, 29.0), (60.0, 25.0)), 5.0, "slow_down", "r", 110.0)
    pilot = Pilot(NET, cruise_alt_m=20.0)
    v = _view()
    pilot.start_leg(leg, 0.0, v)
    assert _stage(pilot) is Stage.WAIT and _specs(pilot.step(v, 2.0, 0.0)) == []
    cmds = _specs(pilot.step(v, 6.0, 0.1))
    assert [c.command for c in cmds] == [MAV_CMD_COMPONENT_ARM_DISARM]
    assert _specs(pilot.step(v, 6.1, 0.2)) == []  # not re-sent before the resend interval
    assert [c.command for c in _specs(pilot.step(v, 6.2, 3.0))] == [MAV_CMD_COMPONENT_ARM_DISARM]
    v.armed = True
    cmds = _specs(pilot.step(v, 7.0, 3.1))
    assert [c.command for c in cmds] == [MAV_CMD_NAV_TAKEOFF] and cmds[0].params[6] == 20.0
    v.landed_state, v.rel_alt_m = M.MAV_LANDED_STATE_IN_AIR, 19.0
    cmds = _specs(pilot.step(v, 15.0, 3.2))
    assert [c.command for c in cmds] == [MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_DO_REPOSITION]
    assert cmds[0].params[1] == 29.0 and pilot.waypoint == 1
    n18 = NET.node(18)
    v.lat_deg, v.lon_deg, v.groundspeed_m_s = n18.lat_deg, n18.lon_deg, 29.0
    cmds = _specs(pilot.step(v, 40.0, 3.3))  # overfly node 18: next waypoint, same speed
    assert pilot.waypoint == 2 and cmds[1].command == MAV_CMD_DO_REPOSITION
    cmds = _specs(pilot.step(v, 70.0, 3.4))  # first phase over: the second speed
    assert cmds[0].command == MAV_CMD_DO_CHANGE_SPEED and cmds[0].params[1] == 25.0
    n118 = NET.node(118)
    v.lat_deg, v.lon_deg, v.groundspeed_m_s = n118.lat_deg, n118.lon_deg, 0.2
    cmds = _specs(pilot.step(v, 120.0, 3.5))
    assert _stage(pilot) is Stage.LAND and [c.command for c in cmds] == [MAV_CMD_NAV_LAND]
    v.climb_m_s = -1.0
    assert _specs(pilot.step(v, 125.0, 9.0)) == []  # descending: no re-send
    v.landed_state = M.MAV_LANDED_STATE_ON_GROUND
    _specs(pilot.step(v, 140.0, 3.7))
    assert _stage(pilot) is Stage.LANDED and pilot.landed_vehicle_s == 140.0
    assert not pilot.busy


def test_pilot_resumes_mid_air_and_after_landing() -> None:
    leg = PlannedLeg(2, (0, 18, 118), ((100.0, 29.0),), 0.0, "maintain", "r", 110.0)
    v = _view(landed_state=M.MAV_LANDED_STATE_IN_AIR, rel_alt_m=30.0)
    n18 = NET.node(18)
    v.lat_deg, v.lon_deg = n18.lat_deg + 0.0001, n18.lon_deg
    p = Pilot(NET)
    p.start_leg(leg, 10.0, v)
    assert p.stage is Stage.CRUISE and p.waypoint == 2
    v2 = _view()
    v2.lat_deg, v2.lon_deg = NET.node(118).lat_deg, NET.node(118).lon_deg
    p2 = Pilot(NET)
    p2.start_leg(leg, 10.0, v2)
    assert p2.stage is Stage.LANDED


def test_energy_watch_confirms_only_sustained_excess() -> None:
    w = EnergyWatch(PAPER_PROFILE, 0.5, epsilon=0.2, confirm_samples=4)
    ex = power_w(PAPER_PROFILE, 29.0, 0.5)
    for t in range(10):
        assert w.sample(float(t), ex * 1.05, 29.0, 29.0) is None
    assert w.sample(10.0, ex * 1.9, 29.0, 29.0) is None  # a spike
    assert w.sample(11.0, ex, 29.0, 29.0) is None
    assert w.sample(12.0, ex * 3, 10.0, 29.0) is None  # not at the commanded speed: ignored
    got = None
    for t in range(20, 26):
        got = got or w.sample(float(t), ex * 1.8, 29.0, 29.0)
    assert got is not None and got.onset_vehicle_s == 20.0
    assert got.multiplier == pytest.approx(1.8)
    assert w.sample(30.0, ex * 2.5, 29.0, 29.0) is None  # latched


def test_vehicle_view_folds_messages() -> None:
    v = VehicleView()
    armed = M.MAV_MODE_FLAG_SAFETY_ARMED
    hb = M.MAVLink_heartbeat_message(
        M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, armed, 4, M.MAV_STATE_ACTIVE, 3
    )
    assert v.on_message(hb, 1) == "HEARTBEAT" and v.armed
    assert v.on_message(hb, 191) is None
    pos = M.MAVLink_global_position_int_message(12_500, 407_469_220, -739_712_200, 40_000,
                                                30_000, 0, 0, 0, 0)  # fmt: skip
    v.on_message(pos, 1)
    assert v.vehicle_s == 12.5 and v.rel_alt_m == 30.0 and v.has_position
    sys_status = M.MAVLink_sys_status_message(0, 0, 0, 0, 15_000, 1_200, 77, 0, 0, 0, 0, 0, 0)
    v.on_message(sys_status, 1)
    assert v.power_w == pytest.approx(180.0) and v.battery_pct == 77.0
    ext = M.MAVLink_extended_sys_state_message(0, M.MAV_LANDED_STATE_IN_AIR)
    v.on_message(ext, 1)
    assert not v.on_ground


def test_plan_dataclass_state() -> None:
    p = Plan(1, (), 0, 0.0, (100.0,) * 3, (0,), (), None)
    s = p.state(REQ)
    assert s.node_id == 0 and s.battery_pct == (100.0, 100.0, 100.0) and p.current is None


def test_old_history_is_labelled_from_the_store(tmp_path: Path) -> None:
    from companion.app.learning import uptime_full_s
    from companion.app.old_history import old_history
    from companion.features.labels import LABEL_EXACT, LABEL_LOWER, LABEL_UNKNOWN
    from companion.features.vectors import FEATURES, IDX
    from companion.store.history import FlightHistory

    def vec(t: float, speed: float = 10.0) -> list[float]:
        v = [float(t)] * len(FEATURES)
        v[IDX["vel_n_m_s"]], v[IDX["vel_e_m_s"]], v[IDX["vel_d_m_s"]] = speed, 0.0, 0.0
        return v

    with FlightHistory.open(tmp_path / "d.sqlite", 1) as h:
        for flight, fail in (("a", 5.0), ("b", None)):
            h.begin_flight(flight, 0.0)
            for t in range(1, 11):
                h.add_features(float(t), vec(t), names=FEATURES)
            h.add_features(11.0, vec(11, speed=0.0), names=FEATURES)  # landed: not cruise
            if fail is not None:
                h.set_label(fail, "soft_failure", 1.5)
        h.begin_flight("now", 0.0)
        h.add_features(1.0, [0.0] * len(FEATURES), names=FEATURES)
        old = old_history(h, PAPER_PROFILE, 0.4)
    assert old.n == 20 and set(old.segment.tolist()) == {0, 1}
    a = old.segment == 0
    assert old.kind[a, 0].tolist() == [LABEL_EXACT] * 10
    assert old.y[a, 0].tolist() == [4.0, 3.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert old.kind[a, 1].tolist() == [LABEL_EXACT] * 10
    assert old.y[a, 1][0] == pytest.approx(uptime_full_s(PAPER_PROFILE, 0.4, 1.5))
    b = old.segment == 1
    assert old.kind[b, 0].tolist() == [LABEL_LOWER] * 10 and old.y[b, 0][0] == 10.0
    assert old.kind[b, 1].tolist() == [LABEL_UNKNOWN] * 10


def test_model_predictions_reach_the_composer_and_the_offline_replay_agrees() -> None:
    from companion.app.learning import (
        LatestPrediction,
        forecast_latest,
        multiplier_from_uptime,
        uptime_full_s,
    )
    from companion.app.mission import ReplayPredictor
    from companion.core.compose import Degradation
    from companion.core.sim import run_mission

    composer = make_composer("heuristic", NET, PAPER_PROFILE)
    leader = MissionLeader(NET, PAPER_PROFILE, composer, REQ, (1, 2, 3), horizon_s=150.0)
    t0 = 10.0
    up = uptime_full_s(PAPER_PROFILE, REQ.packages_kg[1], 1.8)
    assert multiplier_from_uptime(PAPER_PROFILE, REQ.packages_kg[1], up) == pytest.approx(1.8)
    # drone 2's model predicts a failure 30 s after its newest cruise vector (at t0, 5 s on
    # the window's clock); drone 3's sees no precursor (beyond the horizon)
    f2 = forecast_latest(LatestPrediction(30.0, up, 5.0), 2, t0 - 5.0, PAPER_PROFILE, 0.5)
    assert f2 is not None and (f2.drone_id, f2.ttf_s, f2.made_at_vehicle_s) == (2, 30.0, t0)
    assert f2.multiplier == pytest.approx(1.8)
    f3 = FailureForecast(3, 1.0e6, 1.8, t0)
    model = {2: _forecasting(f2), 3: _forecasting(f3)}
    plan = leader.next_plan(leader.initial_plan(1), 1, model, t0)
    first = plan.legs[0]
    assert first.forecasts[0] is None and first.forecasts[2] is None
    assert first.forecasts[1] == (30.0, f2.multiplier)  # the composer took it as it is
    assert "drone 2" in first.reason
    # confirmed in flight at mission 35 s, x1.8: the next leg composes from the confirmation
    st2 = Status(2, 1, "landed", 40.0, True, 200.0, (t0 + 35.0, 1.8))
    plan2 = leader.next_plan(plan, 1, {2: st2}, t0 + 300.0)
    while not plan2.done:
        plan2 = leader.next_plan(plan2, 1, {2: st2}, t0 + 600.0)
    recorded = [list(leg.forecasts) for leg in plan2.legs]
    true = (None, Degradation(35.0, 1.8), None)
    off = run_mission(composer, NET, PAPER_PROFILE, REQ, ReplayPredictor(recorded), true)
    assert [(leg.path, leg.decision.value, leg.phases) for leg in off.legs] == [
        (lp.path, lp.decision, lp.speed_phases) for lp in plan2.legs
    ]
    assert off.delivery_s == pytest.approx(plan2.state_time_s)


def test_pilot_pad_hop_lifts_off_and_lands_without_a_new_leg() -> None:
    leg = PlannedLeg(0, (0, 2), ((60.0, 29.0),), 0.0, "maintain", "r", 60.0)
    n2 = NET.node(2)
    v = _view()
    v.lat_deg, v.lon_deg = n2.lat_deg, n2.lon_deg
    p = Pilot(NET)
    p.start_leg(leg, 100.0, v)  # already on the end pad
    assert _stage(p) is Stage.LANDED and p.landed_vehicle_s == 100.0
    p.start_hop()
    assert p.busy and p.hops == 1
    assert [c.command for c in _specs(p.step(v, 101.0, 0.0))] == [MAV_CMD_COMPONENT_ARM_DISARM]
    v.armed = True
    cmds = _specs(p.step(v, 102.0, 0.1))
    assert [c.command for c in cmds] == [MAV_CMD_NAV_TAKEOFF] and cmds[0].params[6] == 3.0
    v.landed_state, v.rel_alt_m = M.MAV_LANDED_STATE_IN_AIR, 2.8
    assert [c.command for c in _specs(p.step(v, 104.0, 0.2))] == [MAV_CMD_NAV_LAND]
    v.landed_state = M.MAV_LANDED_STATE_ON_GROUND
    _specs(p.step(v, 110.0, 0.3))
    assert _stage(p) is Stage.LANDED and not p.hopping
    assert p.landed_vehicle_s == 100.0  # the leg's landing time is kept
