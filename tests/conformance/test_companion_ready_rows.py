"""Conformance, companion side: readiness before departure and reboot detection, asserted on
the sans-IO CompanionCore fed the messages a real autopilot sends."""

from __future__ import annotations

from pathlib import Path

from companion.mavlink.dialect import mavlink2 as M
from companion.mavlink.names import Event
from tests.companion import mavmsgs as mm
from tests.companion.core_rig import Rig
from tests.conformance.rows import covers


@covers("PREARM_NEED_3D_FIX", "companion")
def test_waits_for_a_3d_fix_and_surfaces_the_autopilots_text(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    r.feed(*r.good(), mm.gps(M.GPS_FIX_TYPE_2D_FIX, 4), mm.text("PreArm: Need 3D Fix"))
    r.tick()
    assert not r.status.ready
    assert r.status.not_ready == "GPS: no 3D fix (fix 2, 4 sats); autopilot: PreArm: Need 3D Fix"
    events, texts = r.ground()
    assert Event.NOT_READY in events
    assert any(t.startswith("D1 not ready: GPS: no 3D fix") for t in texts)
    assert any("vehicle not ready (departure)" in ln and "PreArm: Need 3D Fix" in ln
               for ln in r.lines)  # fmt: skip
    r.tick()
    assert r.ground()[0].count(Event.NOT_READY) == 0  # shown once per change, not every tick
    r.feed(mm.gps())
    r.tick()
    assert r.status.ready and r.status.not_ready == ""
    assert Event.VEHICLE_READY in r.ground()[0]
    assert r.core.report()["readiness"]["autopilot_text"] == "PreArm: Need 3D Fix"


@covers("AP_EKF_STATUS", "companion")
def test_needs_attitude_velocity_and_absolute_position_from_the_ekf(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    r.feed(*r.good(), mm.ekf(M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_CONST_POS_MODE))
    r.tick()
    assert r.status.not_ready == "EKF: position not ok; EKF: constant position mode"
    assert M.MAVLINK_MSG_ID_EKF_STATUS_REPORT in r.sent_intervals()  # asked of ArduPilot
    r.feed(mm.ekf())
    r.tick()
    assert r.status.ready


def test_px4_is_not_asked_for_the_ekf_report_nor_blocked_without_it(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    msgs = [m for m in r.good(M.MAV_AUTOPILOT_PX4) if m.get_type() != "EKF_STATUS_REPORT"]
    r.feed(*msgs)
    r.tick()
    assert r.status.ready
    assert M.MAVLINK_MSG_ID_EKF_STATUS_REPORT not in r.sent_intervals()


@covers("SYS_STATUS_HEALTH", "companion")
def test_a_present_enabled_unhealthy_gps_or_ahrs_blocks(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    bad = mm.SENSORS & ~(M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_AHRS)
    r.feed(*r.good(), mm.sys_status(health=bad))
    r.tick()
    assert r.status.not_ready == "sensors unhealthy: GPS, AHRS"
    not_present = mm.SENSORS & ~M.MAV_SYS_STATUS_SENSOR_GPS
    r.feed(mm.sys_status(health=not_present & ~M.MAV_SYS_STATUS_AHRS, present=not_present))
    r.tick()
    assert r.status.not_ready == "sensors unhealthy: AHRS"  # a GPS not present does not block


@covers("LANDED_STATE", "companion")
def test_the_landed_state_must_be_known(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    r.feed(*r.good(), mm.landed(M.MAV_LANDED_STATE_UNDEFINED))
    r.tick()
    assert r.status.not_ready == "landed state unknown"
    r.feed(mm.landed(M.MAV_LANDED_STATE_ON_GROUND))
    r.tick()
    assert r.status.ready and r.core.view.on_ground


@covers("REBOOT", "companion")
def test_a_reboot_is_detected_the_clock_stays_continuous_and_readiness_is_awaited(
    tmp_path: Path,
) -> None:
    r = Rig(tmp_path)
    r.feed(*r.good(), mm.attitude(500_000))
    r.tick()
    assert r.status.ready and r.core.view.vehicle_s == 500.0
    r.ground()
    queued = r.link.endpoint.commands.pending_count()
    r.feed(mm.attitude(800), mm.heartbeat(M.MAV_STATE_BOOT))  # time_boot_ms restarts
    r.tick()
    # never backwards; the outage counts (here no monotonic gap: the new boot's 0.8 s)
    assert r.core.view.vehicle_s == 500.8
    assert not r.status.ready and r.status.not_ready.startswith("autopilot: booting")
    events, texts = r.ground()
    assert Event.VEHICLE_REBOOTED in events and any("vehicle rebooted" in t for t in texts)
    assert any(ln.startswith("drone 1: vehicle rebooted") for ln in r.lines)
    asked = len(r.link.endpoint.config.telemetry)  # the restarted autopilot is asked again
    assert r.link.endpoint.commands.pending_count() >= queued + asked
    ch = r.core.report()["readiness"]["vehicle_changes"]
    assert [c["kind"] for c in ch] == ["rebooted"]
    r.feed(*r.good(), mm.attitude(2_800))
    r.tick()
    assert r.status.ready and r.core.view.vehicle_s == 502.8
