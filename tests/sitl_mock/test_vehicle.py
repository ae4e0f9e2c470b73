"""The sans-IO vehicle driven in memory by a pymavlink-codec ground station."""

from __future__ import annotations

import math

import pytest

from companion.core.energy import PAPER_PROFILE, power_w
from companion.core.skyway import haversine_m
from sitl_mock.modes import Autopilot, px4_mode
from sitl_mock.scenario import DroneSpec, GroundTruth, LinkLoss, Scenario, SoftFailureSpec
from sitl_mock.vehicle import GROUND_AMSL_M, Phase
from sitl_mock.world import World
from tests.sitl_mock.helpers import HOME, Gcs, M, make_vehicle, small_network

ACCEPTED, DENIED, FAILED, UNSUPPORTED = (
    M.MAV_RESULT_ACCEPTED,
    M.MAV_RESULT_DENIED,
    M.MAV_RESULT_FAILED,
    M.MAV_RESULT_UNSUPPORTED,
)


def airborne(gcs: Gcs, alt_m: float = 20.0) -> None:
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    # ArduPilot takes param7 above home, PX4 above mean sea level
    z = alt_m if gcs.v.autopilot is Autopilot.ARDUPILOT else GROUND_AMSL_M + alt_m
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, z) == ACCEPTED
    gcs.run(alt_m / 2.0 + 8.0)
    assert gcs.v.phase is Phase.AIRBORNE


def node1(world: World) -> tuple[float, float]:
    n = world.network.node(1)
    return n.lat_deg, n.lon_deg


def reposition(gcs: Gcs, lat: float, lon: float, rel_alt: float, speed: float = -1.0) -> int:
    return gcs.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, speed, 1, 0, math.nan,
        round(lat * 1e7), round(lon * 1e7), rel_alt,
    )  # fmt: skip


def test_telemetry_set_and_sim_timestamps() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    msgs = gcs.run(10.0)
    types = {m.get_type() for m in msgs}
    for t in (
        "HEARTBEAT", "SYS_STATUS", "BATTERY_STATUS", "VFR_HUD", "ATTITUDE", "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED", "HIGHRES_IMU", "SCALED_PRESSURE", "NAV_CONTROLLER_OUTPUT",
        "EXTENDED_SYS_STATE",
    ):  # fmt: skip
        assert t in types, t
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert 9 <= len(hb) <= 11  # 1 Hz in simulated time
    att = gcs.last("ATTITUDE", msgs)
    assert att.time_boot_ms == pytest.approx(10_000, abs=100)
    imu = gcs.last("HIGHRES_IMU", msgs)
    assert imu.time_usec == pytest.approx((1.7e9 + 10.0) * 1e6, abs=1e5)
    assert imu.zacc == pytest.approx(-9.81, abs=0.5)  # at rest the IMU feels gravity
    gp = gcs.last("GLOBAL_POSITION_INT", msgs)
    assert (gp.lat / 1e7, gp.lon / 1e7) == pytest.approx(HOME, abs=1e-6)
    assert gp.alt == GROUND_AMSL_M * 1000 and gp.relative_alt == 0
    assert gcs.last("EXTENDED_SYS_STATE", msgs).landed_state == M.MAV_LANDED_STATE_ON_GROUND


@pytest.mark.parametrize(
    ("autopilot", "ap_id", "mode"),
    [(Autopilot.ARDUPILOT, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0), (Autopilot.PX4, M.MAV_AUTOPILOT_PX4,
      px4_mode(4, 3))],
)  # fmt: skip
def test_heartbeat_fields(autopilot: Autopilot, ap_id: int, mode: int) -> None:
    v, _ = make_vehicle(autopilot=autopilot)
    gcs = Gcs(v)
    hb = gcs.last("HEARTBEAT", gcs.run(1.5))
    assert (hb.type, hb.autopilot, hb.custom_mode) == (M.MAV_TYPE_QUADROTOR, ap_id, mode)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == M.MAV_STATE_STANDBY
    gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    hb = gcs.last("HEARTBEAT", gcs.run(1.5))
    # ArduCopter reports STANDBY while landed even when armed (vehicle_system_status tests
    # land_complete); PX4 reports ACTIVE once armed
    armed_status = M.MAV_STATE_STANDBY if autopilot is Autopilot.ARDUPILOT else M.MAV_STATE_ACTIVE
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == armed_status


def test_companion_flow_fly_to_node_land_and_charge() -> None:
    v, world = make_vehicle()
    gcs = Gcs(v)
    airborne(gcs)
    lat, lon = node1(world)
    assert reposition(gcs, lat, lon, 40.0) == ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 12.0, -1) == ACCEPTED
    msgs = gcs.run(25.0)
    vfr = gcs.last("VFR_HUD", msgs)
    assert vfr.groundspeed == pytest.approx(12.0, abs=0.01)
    nav = gcs.last("NAV_CONTROLLER_OUTPUT", msgs)
    assert nav.wp_dist > 0
    gcs.run(40.0)
    s = v.state()
    assert haversine_m(s.lat_deg, s.lon_deg, lat, lon) < 1.0
    assert s.rel_alt_m == pytest.approx(40.0, abs=0.1)
    assert gcs.command(M.MAV_CMD_NAV_LAND) == ACCEPTED
    gcs.run(40.0)
    s = v.state()
    assert s.phase is Phase.LANDED and s.node_id == 1 and s.has_pad
    assert not s.armed  # auto-disarm after landing
    before = s.battery_pct
    msgs = gcs.run(10.0)
    assert v.state().battery_pct - before == pytest.approx(
        100.0 * PAPER_PROFILE.charger_power_w * 10.0 / PAPER_PROFILE.battery_capacity_j, rel=0.02
    )
    assert gcs.last("BATTERY_STATUS", msgs).charge_state == M.MAV_BATTERY_CHARGE_STATE_CHARGING
    texts = [m.text for m in gcs.received if m.get_type() == "STATUSTEXT"]
    assert "Charging on a pad at node 1" in texts
    # taking off releases the pad
    airborne(gcs)
    assert world.pad_state(1).holders == ()


def test_battery_drain_is_the_energy_model() -> None:
    v, world = make_vehicle(spec=DroneSpec(sysid=1, payload_kg=0.7))
    gcs = Gcs(v)
    airborne(gcs)
    lat, lon = node1(world)
    reposition(gcs, lat, lon, 20.0, speed=15.0)
    gcs.run(8.0)  # reach cruise
    assert v.pm.ground_speed_m_s == pytest.approx(15.0)
    e0 = v.battery.energy_j
    gcs.run(10.0)
    used = e0 - v.battery.energy_j
    assert used == pytest.approx(power_w(PAPER_PROFILE, 15.0, 0.7) * 10.0, rel=1e-6)


def test_two_vehicles_share_one_pad_first_come_first_served() -> None:
    world = World(small_network(pads=1))
    a, _ = make_vehicle(world=world, sysid=1)
    b, _ = make_vehicle(world=world, sysid=2)
    ga, gb = Gcs(a), Gcs(b)
    lat, lon = node1(world)
    for g in (ga, gb):
        airborne(g)
        reposition(g, lat, lon, 20.0)
        g.run(60.0)
    ga.command(M.MAV_CMD_NAV_LAND)
    ga.run(30.0)
    gb.t = ga.t
    gb.command(M.MAV_CMD_NAV_LAND)
    gb.run(30.0)
    assert a.state().has_pad and not b.state().has_pad
    assert world.pad_state(1).waiting == (2,)
    e = b.battery.energy_j
    gb.run(5.0)
    assert b.battery.energy_j == e  # waiting, not charging
    ga.t = gb.t
    airborne(ga)  # a leaves: b gets the pad
    assert b.state().has_pad


def test_command_errors_unsupported_denied_failed() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    assert gcs.command(31337) == UNSUPPORTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10) == FAILED  # not armed
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 7) == DENIED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    gcs.guided()
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5000) == DENIED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 500.0, -1) == DENIED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 9, 5.0, -1) == DENIED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, -1, -1) == ACCEPTED  # unchanged
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 99) == DENIED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 1000) == DENIED
    assert reposition(gcs, 95.0, 0.0, 20.0) == DENIED
    assert gcs.command(M.MAV_CMD_INJECT_FAILURE, 5, 1) == UNSUPPORTED
    assert v.stats.unsupported_command == 1
    assert v.stats.malformed >= 2


def test_retried_command_is_idempotent() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20) == ACCEPTED
    gcs.run(3.0)
    # the ACK was lost: the same TAKEOFF resent with confirmation 1 is answered as before ...
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20, confirmation=1) == ACCEPTED
    assert v.pm.target_up_m == 20.0
    gcs.run(15.0)
    # ... while a new TAKEOFF in the air is refused
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20) == FAILED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 8.0, -1) == ACCEPTED
    v.pm.set_speed(5.0)  # something changed meanwhile
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 8.0, -1, confirmation=2) == ACCEPTED
    assert v.pm.speed_m_s == 5.0  # the retry was not executed again
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 8.0, -1) == ACCEPTED
    assert v.pm.speed_m_s == 8.0  # a fresh command (confirmation 0) is


def test_modes_land_rtl_and_set_mode() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    airborne(gcs, 10.0)
    lat, lon = node1(gcs.v.world)
    reposition(gcs, lat, lon, 30.0)
    gcs.run(20.0)
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    assert v.state().mode == "RTL"
    gcs.run(150.0)
    s = v.state()
    assert s.phase is Phase.LANDED
    assert haversine_m(s.lat_deg, s.lon_deg, *HOME) < 1.5
    assert s.node_id == 0  # home is node 0: it landed on a pad there
    # DO_SET_MODE to GUIDED on ArduPilot
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4) == ACCEPTED
    assert gcs.last("HEARTBEAT", gcs.run(1.5)).custom_mode == 4


def test_px4_set_mode_land() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    airborne(gcs, 10.0)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 6) == ACCEPTED
    assert gcs.last("HEARTBEAT", gcs.run(1.5)).custom_mode == px4_mode(4, 6)
    gcs.run(20.0)
    assert v.phase is Phase.LANDED


def test_request_message_and_interval() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    gcs.run(0.5)
    for mid, name in (
        (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION"),
        (M.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION"),
        (M.MAVLINK_MSG_ID_SYSTEM_TIME, "SYSTEM_TIME"),
    ):
        n0 = len(gcs.received)
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, mid) == ACCEPTED
        assert any(m.get_type() == name for m in gcs.received[n0:])
    home = gcs.last("HOME_POSITION")
    assert (home.latitude / 1e7, home.longitude / 1e7) == pytest.approx(HOME, abs=1e-6)
    assert gcs.last("AUTOPILOT_VERSION").capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 500_000) == 0
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) == 0
    msgs = gcs.run(10.0)
    assert 18 <= sum(m.get_type() == "SYSTEM_TIME" for m in msgs) <= 22
    assert not any(m.get_type() == "ATTITUDE" for m in msgs)


def test_param_protocol() -> None:
    v, _ = make_vehicle(autopilot=Autopilot.PX4)
    gcs = Gcs(v)
    gcs.send(M.MAVLink_param_request_list_message(1, 1))
    values = {m.param_id: m for m in gcs.run(0.1) if m.get_type() == "PARAM_VALUE"}
    assert "MPC_XY_CRUISE" in values and values["MPC_XY_CRUISE"].param_count == len(values)
    gcs.send(M.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 9.5, M.MAV_PARAM_TYPE_REAL32))
    assert gcs.last("PARAM_VALUE", gcs.run(0.1)).param_value == pytest.approx(9.5)
    assert v.pm.speed_m_s == pytest.approx(9.5)
    gcs.send(M.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 500.0, M.MAV_PARAM_TYPE_REAL32))
    assert gcs.last("PARAM_VALUE", gcs.run(0.1)).param_value == pytest.approx(9.5)  # rejected
    gcs.send(M.MAVLink_param_request_read_message(1, 1, b"", 0))
    assert gcs.last("PARAM_VALUE", gcs.run(0.1)).param_id == "MAV_SYS_ID"
    gcs.send(M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1))
    assert not [m for m in gcs.run(0.1) if m.get_type() == "PARAM_VALUE"]


def test_mission_upload_download_and_fly() -> None:
    v, world = make_vehicle()
    gcs = Gcs(v)
    lat, lon = node1(world)
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [  # ArduPilot: item 0 is home (overwritten on upload)
        (M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0.0),
        (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 15.0),
        (M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 0.0),
        (M.MAV_CMD_NAV_WAYPOINT, round(lat * 1e7), round(lon * 1e7), 25.0),
        (M.MAV_CMD_NAV_LAND, round(lat * 1e7), round(lon * 1e7), 0.0),
    ]
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    for _ in items:
        req = gcs.last("MISSION_REQUEST_INT", gcs.run(0.1))
        cmd, x, y, z = items[req.seq]
        p1, p2 = (1.0, 11.0) if cmd == M.MAV_CMD_DO_CHANGE_SPEED else (0.0, 0.0)
        gcs.send(
            M.MAVLink_mission_item_int_message(1, 1, req.seq, rel, cmd, 0, 1, p1, p2, 0, 0, x, y, z)
        )
    assert gcs.last("MISSION_ACK", gcs.run(0.1)).type == M.MAV_MISSION_ACCEPTED
    gcs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    assert gcs.last("MISSION_COUNT", gcs.run(0.1)).count == 5
    gcs.send(M.MAVLink_mission_request_int_message(1, 1, 3, 0))
    assert gcs.last("MISSION_ITEM_INT", gcs.run(0.1)).command == M.MAV_CMD_NAV_WAYPOINT
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == ACCEPTED
    msgs = gcs.run(120.0)
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 3, 4]
    assert max(m.groundspeed for m in msgs if m.get_type() == "VFR_HUD") == pytest.approx(11.0)
    assert v.state().node_id == 1 and v.phase is Phase.LANDED
    assert any(m.get_type() == "MISSION_CURRENT" for m in msgs)


def test_mission_upload_retries_a_lost_item() -> None:
    v, _ = make_vehicle(protocol_timeout_s=1.0)
    gcs = Gcs(v)
    gcs.send(M.MAVLink_mission_count_message(1, 1, 1, 0))
    msgs = gcs.run(2.5)  # no answer: the vehicle asks again
    assert sum(m.get_type() == "MISSION_REQUEST_INT" for m in msgs) >= 3


def test_soft_failure_multiplier_and_signature() -> None:
    spec = DroneSpec(sysid=1, soft_failure=SoftFailureSpec(at_s=40.0, multiplier=2.0))
    truth = GroundTruth(Scenario(drones={1: spec}), "paper")
    v, world = make_vehicle(spec=spec)
    v.truth = truth
    truth.add_drone(1, 0.0, 0, 100.0)
    gcs = Gcs(v)
    airborne(gcs)
    lat, lon = node1(world)
    reposition(gcs, lat, lon, 20.0, speed=15.0)
    gcs.run(30.0 - gcs.t)
    before = gcs.run(8.0)  # steady cruise until t = 38 s
    p_before = v.battery.power_w
    gcs.run(2.0)
    after = gcs.run(5.0)  # the failure began at t = 40 s
    assert v.pm.ground_speed_m_s == pytest.approx(15.0)
    assert v.battery.power_w == pytest.approx(2.0 * p_before, rel=1e-6)
    assert v.state().soft_failure

    def spread(msgs: list[object], field: str) -> float:
        vals = [getattr(m, field) for m in msgs if m.get_type() == "HIGHRES_IMU"]  # type: ignore[attr-defined]
        mean = sum(vals) / len(vals)
        return math.sqrt(sum((x - mean) ** 2 for x in vals) / len(vals))

    assert spread(after, "xacc") > 2.0 * spread(before, "xacc")
    nav = [m for m in after if m.get_type() == "NAV_CONTROLLER_OUTPUT"]
    assert max(abs(m.xtrack_error) for m in nav) > 1.0
    assert max(abs(m.aspd_error) for m in nav) > 0.3
    assert truth.drones[1]["soft_failures"][0]["time_s"] == pytest.approx(40.0, abs=0.06)


def test_hard_failure_at_empty_battery() -> None:
    v, _ = make_vehicle(spec=DroneSpec(sysid=1, battery_pct=4.0))
    gcs = Gcs(v)
    airborne(gcs, 10.0)
    msgs = gcs.run(60.0)
    assert v.phase is Phase.STOPPED and not v.armed
    assert v.pm.up_m == 0.0
    assert gcs.last("HEARTBEAT", msgs).system_status == M.MAV_STATE_EMERGENCY
    assert any(m.get_type() == "STATUSTEXT" for m in msgs)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED


def test_inject_failure_battery_and_motor() -> None:
    v, _ = make_vehicle()
    gcs = Gcs(v)
    airborne(gcs, 10.0)
    p = v.battery.power_w
    unit_batt, unit_motor = M.FAILURE_UNIT_SYSTEM_BATTERY, M.FAILURE_UNIT_SYSTEM_MOTOR
    assert gcs.command(M.MAV_CMD_INJECT_FAILURE, unit_batt, M.FAILURE_TYPE_WRONG) == ACCEPTED
    gcs.run(1.0)
    assert v.battery.power_w == pytest.approx(2.0 * p, rel=1e-3)
    assert gcs.command(M.MAV_CMD_INJECT_FAILURE, unit_batt, M.FAILURE_TYPE_OK) == ACCEPTED
    assert gcs.command(M.MAV_CMD_INJECT_FAILURE, unit_motor, M.FAILURE_TYPE_OFF) == ACCEPTED
    gcs.run(30.0)
    assert v.phase is Phase.STOPPED


def test_link_loss_window() -> None:
    spec = DroneSpec(sysid=1, link_loss=(LinkLoss(5.0, 10.0),))
    v, _ = make_vehicle(spec=spec)
    gcs = Gcs(v)
    assert gcs.run(5.0)
    assert gcs.run(5.0) == []
    gcs.t = 6.0
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    assert v.stats.link_dropped_in == 1
    gcs.t = 10.0
    assert gcs.run(2.0)


def test_signing_rejects_unsigned_and_accepts_signed() -> None:
    key = bytes(range(32))
    v, _ = make_vehicle(sign_key=key)
    plain = Gcs(v)
    assert plain.mav.signing.secret_key is None
    plain.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert v.stats.bad_signature == 1 and not v.armed
    signed = Gcs(v, key=key)
    signed.t = plain.t
    assert signed.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    frame = v.datagrams_to_send(signed.t + 1.0)[0]
    assert frame[2] & M.MAVLINK_IFLAG_SIGNED


def test_other_system_and_position_target() -> None:
    v, world = make_vehicle()
    gcs = Gcs(v)
    gcs.send(M.MAVLink_command_long_message(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert v.stats.other_target == 1 and not v.armed
    airborne(gcs)
    lat, lon = node1(world)
    gcs.send(
        M.MAVLink_set_position_target_global_int_message(
            0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000,
            round(lat * 1e7), round(lon * 1e7), 30.0, 0, 0, 0, 0, 0, 0, 0, 0,
        )
    )  # fmt: skip
    gcs.run(80.0)
    s = v.state()
    assert haversine_m(s.lat_deg, s.lon_deg, lat, lon) < 1.0 and s.rel_alt_m == pytest.approx(30)
