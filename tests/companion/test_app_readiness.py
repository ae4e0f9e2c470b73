"""Readiness (companion.app.readiness) and the bounded departure gate (companion.app.departure)."""

from __future__ import annotations

from companion.app.departure import DepartureGate
from companion.app.readiness import Readiness, ReadinessCheck, is_refusal_text, readiness_requests
from companion.mavlink.dialect import mavlink2 as M
from tests.companion import mavmsgs as mm


def _all_good(r: ReadinessCheck, t: float = 0.0) -> None:
    for m in (mm.heartbeat(), mm.sys_status(), mm.gps(), mm.ekf(), mm.landed()):
        assert r.on_message(m, t)


def test_no_heartbeat_is_not_ready() -> None:
    r = ReadinessCheck().check(0.0)
    assert not r.ready and r.reason == "no heartbeat from the autopilot"


def test_every_signal_good_is_ready() -> None:
    r = ReadinessCheck()
    _all_good(r)
    assert r.check(0.1) == Readiness(True, "")


def test_the_reason_names_gps_ekf_and_the_autopilots_text_in_one_line() -> None:
    r = ReadinessCheck()
    _all_good(r)
    r.on_message(mm.gps(M.GPS_FIX_TYPE_NO_FIX, 0), 1.0)
    r.on_message(mm.ekf(M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_CONST_POS_MODE), 1.0)
    r.on_message(mm.text("PreArm: Need 3D Fix"), 1.5)
    got = r.check(2.0)
    assert not got.ready
    assert got.reason == (
        "GPS: no 3D fix (fix 1, 0 sats); EKF: position not ok; EKF: constant position mode; "
        "autopilot: PreArm: Need 3D Fix"
    )
    assert (got.autopilot_text, got.autopilot_text_s) == ("PreArm: Need 3D Fix", 1.5)
    assert "\n" not in got.reason


def test_a_refusal_text_alone_does_not_block_but_is_kept() -> None:
    r = ReadinessCheck()
    _all_good(r)
    r.on_message(mm.text("PreArm: Need 3D Fix"), 1.0)
    got = r.check(1.0)
    assert got.ready and got.autopilot_text == "PreArm: Need 3D Fix"
    assert not r.on_message(mm.text("EKF3 IMU0 is using GPS"), 2.0)  # not a refusal
    assert r.check(2.0).autopilot_text == "PreArm: Need 3D Fix"


def test_refusal_texts_of_both_stacks() -> None:
    for t in ("PreArm: EKF attitude is bad", "Arm: Throttle too high", "Arming denied! x",
              "Preflight Fail: ekf2 missing data"):  # fmt: skip
        assert is_refusal_text(t)
    assert not is_refusal_text("Throttle armed")


def test_signals_never_sent_block_only_during_the_grace() -> None:
    r = ReadinessCheck(absent_after_s=3.0)
    r.on_message(mm.heartbeat(), 10.0)
    early = r.check(11.0)
    assert not early.ready
    assert early.reason == (
        "waiting for SYS_STATUS; waiting for GPS_RAW_INT; waiting for EKF_STATUS_REPORT; "
        "waiting for EXTENDED_SYS_STATE"
    )
    assert r.check(13.0).ready  # none was sent: not sent by this vehicle


def test_px4_needs_no_ekf_status_report() -> None:
    r = ReadinessCheck()
    for m in (mm.heartbeat(autopilot=M.MAV_AUTOPILOT_PX4), mm.sys_status(), mm.gps(),
              mm.landed()):  # fmt: skip
        r.on_message(m, 0.0)
    assert r.check(0.5).ready
    assert readiness_requests(M.MAV_AUTOPILOT_PX4, 2.0) == ()
    assert readiness_requests(M.MAV_AUTOPILOT_ARDUPILOTMEGA, 2.0) == (
        (M.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 2.0),
    )


def test_heartbeat_state_booting_or_calibrating_blocks() -> None:
    r = ReadinessCheck()
    _all_good(r)
    r.on_message(mm.heartbeat(M.MAV_STATE_BOOT), 1.0)
    assert r.check(1.0).reason == "autopilot: booting"
    r.on_message(mm.heartbeat(M.MAV_STATE_CALIBRATING), 1.0)
    assert r.check(1.0).reason == "autopilot: calibrating"
    r.on_message(mm.heartbeat(M.MAV_STATE_ACTIVE), 1.0)
    assert r.check(1.0).ready


def test_ekf_uninitialised_blocks() -> None:
    r = ReadinessCheck()
    _all_good(r)
    r.on_message(mm.ekf(0), 1.0)
    assert r.check(1.0).reason == "EKF: not initialised"
    r.on_message(mm.ekf(M.EKF_UNINITIALIZED | M.EKF_ATTITUDE), 1.0)
    assert r.check(1.0).reason == "EKF: not initialised"


def test_prearm_bit_present_and_unhealthy_blocks() -> None:
    r = ReadinessCheck()
    _all_good(r)
    pre = M.MAV_SYS_STATUS_PREARM_CHECK
    r.on_message(mm.sys_status(health=mm.SENSORS, present=mm.SENSORS | pre), 1.0)
    assert r.check(1.0).reason == "autopilot: pre-arm checks failing"
    r.on_message(mm.sys_status(health=mm.SENSORS | pre, present=mm.SENSORS | pre), 1.0)
    assert r.check(1.0).ready


def test_gate_waits_shows_each_reason_once_and_ends_when_ready() -> None:
    g = DepartureGate(2, 120.0)
    g.start(5.0, "departure")
    bad = Readiness(False, "GPS: no 3D fix (fix 1, 0 sats)")
    assert g.step(bad, 5.1).new_reason == bad.reason
    assert g.step(bad, 5.2).new_reason is None  # unchanged: not shown again
    done = g.step(Readiness(True, ""), 9.0)
    assert done.became_ready and not g.waiting
    assert g.waited_s == [("departure", 4.0)]


def test_gate_times_out_once_with_a_one_line_error_naming_the_drone() -> None:
    g = DepartureGate(2, 120.0)
    g.start(0.0, "departure")
    bad = Readiness(False, "GPS: no 3D fix; autopilot: PreArm: Need 3D Fix")
    assert g.step(bad, 119.9).timed_out is None
    out = g.step(bad, 120.0).timed_out
    assert out == "drone 2 not ready after 120 s: GPS: no 3D fix; autopilot: PreArm: Need 3D Fix"
    assert g.step(bad, 121.0).timed_out is None


def test_what_a_real_arducopter_4_0_sitl_sends_is_read_right() -> None:
    """Values probed on ArduCopter V4.0.0-dev SITL (docs/companion.md "Readiness"): SYS_STATUS
    with position controllers present but not enabled, no PREARM_CHECK bit; GPS fix 6 from the
    start; EKF flags 0x0, then 0xA5 (constant position mode), then 0x33F once it uses GPS."""
    r = ReadinessCheck()
    r.on_message(mm.heartbeat(M.MAV_STATE_STANDBY), 0.0)
    r.on_message(mm.sys_status(health=0x3719C2F, present=0x361FC2F), 0.6)
    r.on_message(mm.gps(M.GPS_FIX_TYPE_RTK_FIXED, 10), 0.6)
    r.on_message(mm.landed(), 0.6)
    r.on_message(mm.ekf(0x0), 0.8)
    assert r.check(0.8).reason == "EKF: not initialised"
    r.on_message(mm.ekf(0xA5), 1.1)
    r.on_message(mm.text("PreArm: Need 3D Fix"), 3.3)
    assert r.check(3.3).reason == (
        "EKF: velocity, position not ok; EKF: constant position mode; "
        "autopilot: PreArm: Need 3D Fix"
    )
    r.on_message(mm.ekf(0x33F), 7.9)
    assert r.check(7.9).ready


def test_enabled_flags_differ_from_present_ones() -> None:
    """SYS_STATUS sends present and enabled separately: only enabled sensors are judged."""
    r = ReadinessCheck()
    _all_good(r)
    gps = M.MAV_SYS_STATUS_SENSOR_GPS
    r.on_message(
        mm.wire(
            M.MAVLink_sys_status_message(
                mm.SENSORS, mm.SENSORS & ~gps, mm.SENSORS & ~gps, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        ),
        1.0,
    )
    assert r.check(1.0).ready


def test_a_signal_known_not_to_come_does_not_block() -> None:
    r = ReadinessCheck(absent_after_s=10.0)
    for m in (mm.heartbeat(), mm.sys_status(), mm.gps(), mm.landed()):
        r.on_message(m, 0.0)
    assert r.check(1.0).reason == "waiting for EKF_STATUS_REPORT"
    r.not_sent.add(M.MAVLINK_MSG_ID_EKF_STATUS_REPORT)  # the vehicle refused the stream
    assert r.check(1.0).ready
