"""The fleet reducer: per-system state, link loss, companion status, alerts."""

from __future__ import annotations

import os
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as m

from groundlink.fleet import FleetConfig, FleetReducer
from groundlink.modes import mode_name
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


def test_soft_failure_confirmed_from_companion_statustext() -> None:
    r = FleetReducer()
    feed(r, Vehicle(4), heartbeat(), T0)
    feed(r, Vehicle(4, 191), m.MAVLink_statustext_message(2, b"SOFT FAILURE CONFIRMED aileron"), T0)
    kinds = [a.kind for a in r.snapshot(T0).alerts]
    assert kinds == ["soft_failure_confirmed"]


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
