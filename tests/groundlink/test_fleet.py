"""The fleet reducer: per-system state, link loss, companion status, alerts."""

from __future__ import annotations

from typing import Any

import pytest

from companion.mavlink.dialect import mavlink2 as m
from companion.mavlink.modes import mode_name
from companion.mavlink.names import OOD_WARN_Z, Event
from groundlink.fleet import FleetConfig, FleetReducer
from groundlink.synth import SwarmSpec, swarm_frames
from groundlink.tlog import StreamParser

T0 = 1_700_000_000.0


class Vehicle:
    """Packs messages from one (sysid, compid) with pymavlink's codec."""

    def __init__(self, sysid: int, compid: int = 1) -> None:
        self.mav = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = StreamParser()

    def frames(self, msg: Any, seq: int | None = None) -> Any:
        if seq is not None:
            self.mav.seq = seq
        raw = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return self.parser.feed(raw, 0)


def heartbeat(status: int = m.MAV_STATE_ACTIVE, custom: int = 3, mav_type: int = 2) -> Any:
    return m.MAVLink_heartbeat_message(
        mav_type, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, custom, status, 3
    )


def feed(reducer: FleetReducer, v: Vehicle, msg: Any, now: float, seq: int | None = None) -> None:
    for f in v.frames(msg, seq):
        reducer.apply(f, now)


def test_swarm_state_and_alerts() -> None:
    spec = SwarmSpec(n_vehicles=5, duration_s=3.0, failing_sysids=(3,), low_battery_sysids=(4,))
    r = FleetReducer()
    last = 0.0
    for f in swarm_frames(spec):
        last = f.timestamp_us * 1e-6
        r.apply(f, last)
    state = r.snapshot(last)
    assert [s.sysid for s in state.systems] == [1, 2, 3, 4, 5]
    s1 = state.systems[0]
    assert s1.vehicle_type == "QUADROTOR"
    assert s1.autopilot == "ARDUPILOTMEGA"
    assert s1.mode == "AUTO"
    assert s1.armed is True
    assert s1.battery_v == pytest.approx(15.8, abs=0.1)
    assert s1.battery_a == pytest.approx(12.5)
    assert s1.groundspeed_m_s == pytest.approx(8.1)
    assert s1.altitude_m == pytest.approx(30.0)
    assert s1.yaw_deg == pytest.approx(89.95, abs=0.1)
    assert s1.link_loss_pct == 0.0
    assert s1.companion is not None and s1.companion.speed_cmd_m_s == pytest.approx(10.0)
    s3 = state.systems[2]
    assert s3.companion is not None
    assert s3.companion.ttf_s == pytest.approx(42.0)
    assert s3.companion.dls == pytest.approx(0.14)
    assert s3.companion.last_text is not None and "predicted" in s3.companion.last_text
    kinds = {(a.sysid, a.kind) for a in state.alerts}
    assert (3, "soft_failure_predicted") in kinds
    assert (4, "low_battery") in kinds
    assert not any(k == "link_lost" for _, k in kinds)
    assert state.summary.vehicles == 5
    assert state.summary.failing == 1
    assert state.summary.max_sls == pytest.approx(0.14)
    # 10 s later with no traffic, every vehicle's link is lost
    later = r.snapshot(last + 10.0)
    assert later.summary.link_lost == 5


def test_link_loss_from_sequence_gaps() -> None:
    r = FleetReducer()
    v = Vehicle(7)
    for seq in (0, 1, 2, 5, 6):  # 3 and 4 lost
        feed(r, v, heartbeat(), T0, seq)
    s = r.snapshot(T0).systems[0]
    assert s.link_loss_pct == pytest.approx(100 * 2 / 7)


def test_duplicates_and_late_frames_are_not_losses() -> None:
    r = FleetReducer()
    v = Vehicle(7)
    for seq in (0, 0, 1, 1, 3, 2, 4, 5):  # duplicates, 2 arrives after 3
        feed(r, v, heartbeat(), T0, seq)
    assert r.snapshot(T0).systems[0].link_loss_pct == 0.0


def test_sender_restart_resynchronises() -> None:
    r = FleetReducer()
    v = Vehicle(7)
    for seq in [*range(100, 120), *range(80, 90)]:  # restarted 40 behind
        feed(r, v, heartbeat(), T0, seq)
    assert r.snapshot(T0).systems[0].link_loss_pct == 0.0


def test_hard_failure_from_emergency_state() -> None:
    r = FleetReducer()
    feed(r, Vehicle(2), heartbeat(status=m.MAV_STATE_EMERGENCY), T0)
    alerts = r.snapshot(T0).alerts
    assert [(a.sysid, a.kind) for a in alerts] == [(2, "hard_failure")]


def event(code: Event) -> Any:
    return m.MAVLink_named_value_int_message(0, b"EVENT", int(code))


def test_soft_failure_confirmed_from_companion_event() -> None:
    r = FleetReducer()
    feed(r, Vehicle(4), heartbeat(), T0)
    feed(r, Vehicle(4, 191), event(Event.SOFT_FAILURE_CONFIRMED), T0)
    state = r.snapshot(T0)
    assert [a.kind for a in state.alerts] == ["soft_failure_confirmed"]
    assert state.systems[0].companion is not None
    assert state.systems[0].companion.last_event == "soft failure confirmed"
    assert [(e.sysid, e.source, e.text) for e in state.log] == [
        (4, "companion", "event: soft failure confirmed")
    ]


def test_readiness_and_reboot_events_are_logged_with_their_severity() -> None:
    r = FleetReducer()
    feed(r, Vehicle(2), heartbeat(), T0)
    cc = Vehicle(2, 191)
    feed(r, cc, event(Event.NOT_READY), T0)
    feed(
        r, cc, m.MAVLink_statustext_message(4, b"D2 not ready: GPS: no 3D fix (fix 1, 0 sats)"), T0
    )
    feed(r, cc, event(Event.VEHICLE_REBOOTED), T0 + 1)
    feed(r, cc, event(Event.MISSION_ABORTED), T0 + 2)
    s = r.snapshot(T0 + 2)
    assert [(e.severity, e.text) for e in s.log] == [
        (4, "event: not ready"),
        (4, "D2 not ready: GPS: no 3D fix (fix 1, 0 sats)"),
        (4, "event: vehicle rebooted"),
        (3, "event: mission aborted"),
    ]
    comp = s.systems[0].companion
    assert comp is not None and comp.last_event == "mission aborted"


def test_statustext_words_raise_no_alert_they_go_to_the_log() -> None:
    r = FleetReducer()
    feed(r, Vehicle(4), heartbeat(), T0)
    feed(r, Vehicle(4, 191), m.MAVLink_statustext_message(2, b"SOFT FAILURE CONFIRMED"), T0)
    feed(r, Vehicle(4), m.MAVLink_statustext_message(4, b"hard failure"), T0 + 1)
    s = r.snapshot(T0 + 1)
    assert s.alerts == ()
    assert s.systems[0].last_text == "hard failure"
    assert [(e.time_s, e.compid, e.severity, e.source) for e in s.log] == [
        (T0, 191, 2, "companion"),
        (T0 + 1, 1, 4, "vehicle"),
    ]
    assert [e.seq for e in s.log] == [1, 2]


def test_prediction_event_then_withdrawn() -> None:
    r = FleetReducer()
    feed(r, Vehicle(4), heartbeat(), T0)
    cc = Vehicle(4, 191)
    feed(r, cc, event(Event.SOFT_FAILURE_PREDICTED), T0)
    assert [a.kind for a in r.snapshot(T0).alerts] == ["soft_failure_predicted"]
    feed(r, cc, event(Event.PREDICTION_WITHDRAWN), T0 + 1)
    assert r.snapshot(T0 + 1).alerts == ()
    feed(r, cc, event(Event.HARD_FAILURE), T0 + 2)
    feed(r, cc, m.MAVLink_named_value_int_message(0, b"EVENT", 99), T0 + 2)  # unknown: logged
    state = r.snapshot(T0 + 2)
    assert [a.kind for a in state.alerts] == ["hard_failure"]
    assert state.log[-1].text == "event 99"


def test_negative_current_is_charging_only_minus_one_is_unknown() -> None:
    r = FleetReducer()
    v = Vehicle(3)
    feed(r, v, heartbeat(), T0)
    # drone on the pad charging at 13.2 A (MAVLink: -1 means "not measured", < 0 charges)
    feed(r, v, m.MAVLink_sys_status_message(0, 0, 0, 0, 16000, -1320, 60, 0, 0, 0, 0, 0, 0), T0)
    assert r.snapshot(T0).systems[0].battery_a == pytest.approx(-13.2)
    volts = [4000] * 4 + [65535] * 6
    feed(r, v, m.MAVLink_battery_status_message(0, 1, 1, 2500, volts, -1, -1, -1, 61), T0)
    s = r.snapshot(T0).systems[0]
    assert s.battery_a == pytest.approx(-13.2)  # -1: not measured, the last value stays
    assert s.battery_pct == 61.0
    feed(r, v, m.MAVLink_battery_status_message(0, 1, 1, 2500, volts, -250, -1, -1, 62), T0)
    assert r.snapshot(T0).systems[0].battery_a == pytest.approx(-2.5)


def test_gps_fix_and_satellites() -> None:
    r = FleetReducer()
    v = Vehicle(1)
    feed(r, v, heartbeat(), T0)
    feed(r, v, m.MAVLink_gps_raw_int_message(0, 6, 1, 2, 3, 90, 120, 0, 0, 17), T0)
    s = r.snapshot(T0).systems[0]
    assert (s.gps_fix, s.gps_sats) == ("RTK", 17)
    feed(r, v, m.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 0, 0, 0, 0, 255), T0)
    s = r.snapshot(T0).systems[0]
    assert (s.gps_fix, s.gps_sats) == ("noFix", None)


def test_health_from_sys_status_ekf_and_prearm() -> None:
    r = FleetReducer()
    v = Vehicle(1)
    feed(r, v, heartbeat(), T0)
    gps, mag = m.MAV_SYS_STATUS_SENSOR_GPS, m.MAV_SYS_STATUS_SENSOR_3D_MAG
    # GPS present, enabled, unhealthy; MAG present, not enabled, unhealthy (not a problem)
    feed(r, v, m.MAVLink_sys_status_message(gps | mag, gps, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0), T0)
    h = r.snapshot(T0).systems[0].health
    assert h is not None and h.unhealthy == ("GPS",) and h.short == "GPS"
    good = 1 | 2 | 4 | 8 | 16 | 32
    feed(r, v, m.MAVLink_ekf_status_report_message(good, 0.1, 0.1, 0.1, 0.9, 0.0), T0)
    h = r.snapshot(T0).systems[0].health
    assert h is not None and h.ekf_ok is False and "mag variance" in h.ekf_detail
    assert h.short == "GPS EKF"
    feed(r, v, m.MAVLink_sys_status_message(gps, gps, gps, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0), T0)
    feed(r, v, m.MAVLink_ekf_status_report_message(good, 0.1, 0.1, 0.1, 0.1, 0.0), T0)
    disarmed = m.MAVLink_heartbeat_message(2, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 3, 3)
    feed(r, v, disarmed, T0)
    feed(r, v, m.MAVLink_statustext_message(3, b"PreArm: Compass not calibrated"), T0)
    h = r.snapshot(T0).systems[0].health
    assert h is not None and h.prearm_text == "PreArm: Compass not calibrated"
    assert h.short == "PreArm"
    feed(r, v, heartbeat(), T0 + 1)  # armed: pre-arm messages no longer apply
    h = r.snapshot(T0 + 1).systems[0].health
    assert h is not None and h.ok and h.short == "OK"


def test_mission_progress_and_ood_from_companion_values() -> None:
    r = FleetReducer()
    feed(r, Vehicle(2), heartbeat(), T0)
    cc = Vehicle(2, 191)
    values = {
        "LEG": 2, "LEGS": 3, "NEXT_NODE": 7, "NODE_DIST": 850.0, "MISSION_S": 512.0,
        "ETA_S": 910.0, "LEG_ETA": 600.0, "WIN_ST": 700.0, "WIN_ET": 900.0, "OOD": OOD_WARN_Z + 1.2,
    }  # fmt: skip
    for key, value in values.items():
        feed(r, cc, m.MAVLink_named_value_float_message(0, key.encode(), value), T0)
    c = r.snapshot(T0).systems[0].companion
    assert c is not None
    assert (c.leg, c.legs, c.next_node) == (2, 3, 7)
    assert c.node_dist_m == pytest.approx(850.0)
    assert (c.mission_s, c.eta_s, c.leg_eta_s) == (512.0, 910.0, 600.0)
    assert (c.window_start_s, c.window_end_s) == (700.0, 900.0)
    assert c.eta_vs_window == "late"
    assert c.out_of_domain
    feed(r, cc, m.MAVLink_named_value_float_message(0, b"OOD", OOD_WARN_Z + 2.0), T0)
    feed(r, cc, m.MAVLink_named_value_float_message(0, b"OOD", OOD_WARN_Z - 0.5), T0)
    state = r.snapshot(T0)
    c = state.systems[0].companion
    assert c is not None and not c.out_of_domain
    assert [(e.severity, e.text) for e in state.log] == [
        (4, f"prediction outside training data (OOD z {OOD_WARN_Z + 1.2:.1f} > {OOD_WARN_Z:g})"),
        (6, "prediction back inside training data"),
    ]


def test_statustext_from_autopilot_is_not_companion_status() -> None:
    r = FleetReducer()
    feed(r, Vehicle(4), m.MAVLink_statustext_message(2, b"soft failure confirmed"), T0)
    s = r.snapshot(T0)
    assert s.systems[0].companion is None
    assert s.alerts == ()


def test_gcs_is_not_a_vehicle() -> None:
    r = FleetReducer()
    gcs = m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    feed(r, Vehicle(255, 190), gcs, T0)
    state = r.snapshot(T0 + 60)
    assert state.systems[0].is_gcs
    assert state.summary.vehicles == 0
    assert state.alerts == ()


def test_low_battery_threshold_is_configurable() -> None:
    r = FleetReducer(FleetConfig(low_battery_pct=50.0))
    v = Vehicle(1)
    feed(r, v, heartbeat(), T0)
    feed(r, v, m.MAVLink_sys_status_message(0, 0, 0, 0, 15000, 100, 40, 0, 0, 0, 0, 0, 0), T0)
    s = r.snapshot(T0)
    assert [a.kind for a in s.alerts] == ["low_battery"]
    assert s.systems[0].battery_start_pct == 40.0


def test_modes_are_decoded() -> None:
    assert mode_name(3, 2, 1, 5) == "LOITER"  # ArduCopter
    assert mode_name(3, 1, 1, 10) == "AUTO"  # ArduPlane
    assert mode_name(3, 12, 1, 19) == "MANUAL"  # ArduSub
    assert mode_name(3, 10, 1, 4) == "HOLD"  # Rover
    assert mode_name(12, 2, 1, (4 << 16) | (4 << 24)) == "AUTO.MISSION"  # PX4
    assert mode_name(12, 2, 1, 3 << 16) == "POSCTL"
    assert mode_name(3, 2, 0, 5).startswith("BASE(")
    assert mode_name(3, 2, 1, 99) == "CUSTOM(99)"


def test_modes_seen_accumulate() -> None:
    r = FleetReducer()
    v = Vehicle(1)
    for custom in (0, 5, 6, 5):
        feed(r, v, heartbeat(custom=custom), T0)
    assert r.snapshot(T0).systems[0].modes_seen == ("STABILIZE", "LOITER", "RTL")


def test_plan_not_held_is_shown_by_its_label_as_a_warning() -> None:
    r = FleetReducer()
    feed(r, Vehicle(2), heartbeat(), T0)
    feed(r, Vehicle(2, 191), event(Event.PLAN_NOT_HELD), T0)
    s = r.snapshot(T0)
    assert [(e.severity, e.text) for e in s.log] == [(4, "event: plan not held")]
    comp = s.systems[0].companion
    assert comp is not None and comp.last_event == "plan not held"
