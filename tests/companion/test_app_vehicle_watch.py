"""VehicleWatch: the departure wait, a restarted companion joining a departed swarm, and what
each vehicle change leads to."""

from __future__ import annotations

from companion.app.reboot import ChangeKind, VehicleChange
from companion.app.vehicle_watch import VehicleWatch
from companion.mavlink.names import Event
from tests.companion import mavmsgs as mm


def test_the_departure_wait_starts_at_the_first_heartbeat_and_times_out_from_it() -> None:
    w = VehicleWatch(3, ready_timeout_s=5.0)
    assert w.step(0.0, None, departed=False) == [] and not w.holding
    w.on_message(mm.heartbeat(), 3, 2.0)
    notes = w.step(2.5, None, departed=False)
    assert w.holding and [n.event for n in notes] == [Event.NOT_READY]
    assert w.step(6.9, None, departed=False) == []
    out = w.step(7.0, None, departed=False)
    assert [n.event for n in out] == [Event.MISSION_ABORTED]
    assert w.stopped is not None and w.stopped.startswith("drone 3 not ready after 5 s: waiting")


def test_a_companion_that_finds_the_swarm_departed_does_not_hold_it() -> None:
    w = VehicleWatch(3, ready_timeout_s=10.0)
    w.on_message(mm.heartbeat(), 3, 0.0)
    w.step(0.1, None, departed=False)
    assert w.holding
    w.step(0.2, None, departed=True)  # it adopted a plan with legs (restarted mid-mission)
    assert not w.holding
    assert w.step(20.0, None, departed=True) == [] and w.stopped is None


def test_a_reboot_mid_leg_waits_again_and_asks_for_the_leg_to_resume() -> None:
    w = VehicleWatch(3, ready_timeout_s=10.0)
    ch = VehicleChange(ChangeKind.REBOOTED, "time_boot_ms went back", 100.0)
    notes = w.on_change(ch, 5.0, busy=True)
    assert [n.event for n in notes] == [Event.VEHICLE_REBOOTED]
    assert "the leg resumes when it is ready" in notes[0].line
    assert w.holding and w.resume_needed and w.stopped is None
    assert w.readiness.first_heartbeat_s is None  # a fresh check: the autopilot restarted


def test_another_system_id_stops_the_mission_with_the_reason() -> None:
    w = VehicleWatch(3, ready_timeout_s=10.0)
    ch = VehicleChange(ChangeKind.SYSID_CHANGED, "system id 3 -> 7 on the vehicle link")
    notes = w.on_change(ch, 5.0, busy=False)
    assert [n.event for n in notes] == [Event.VEHICLE_REPLACED, Event.MISSION_ABORTED]
    assert w.stopped == "drone 3 vehicle replaced: system id 3 -> 7 on the vehicle link"
    assert w.report()["vehicle_changes"][0]["kind"] == "system id changed"


def test_refusals_while_arming_are_told_once_per_text() -> None:
    w = VehicleWatch(3, ready_timeout_s=5.0)
    w.on_message(mm.text("PreArm: Need 3D Fix"), 3, 1.0)
    assert w.refusals(False, 10.0) == []  # not arming: readiness shows it
    out = w.refusals(True, 10.0)
    assert [n.line for n in out] == ["drone 3: the autopilot refuses to arm: PreArm: Need 3D Fix"]
    w.on_message(mm.text("PreArm: Need 3D Fix"), 3, 2.0)  # repeated: not told again
    assert w.refusals(True, 11.0) == []
    w.on_message(mm.text("Arm: Throttle too high"), 3, 3.0)
    assert len(w.refusals(True, 12.0)) == 1
    assert [r["text"] for r in w.report()["refused"]] == [
        "PreArm: Need 3D Fix",
        "Arm: Throttle too high",
    ]
