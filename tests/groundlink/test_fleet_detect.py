"""The ground station shows the online detection's event (issue 15, code 23) by its label."""

from __future__ import annotations

from companion.mavlink.names import Event
from groundlink.fleet import FleetReducer
from tests.groundlink.test_fleet import T0, Vehicle, event, feed, heartbeat


def test_fault_detected_event_is_logged_as_a_warning_with_its_label() -> None:
    assert Event.FAULT_DETECTED.value == 23 and Event(23).label == "fault detected"
    r = FleetReducer()
    feed(r, Vehicle(3), heartbeat(), T0)
    feed(r, Vehicle(3, 191), event(Event.FAULT_DETECTED), T0 + 1)
    s = r.snapshot(T0 + 1)
    assert [(e.sysid, e.severity, e.text) for e in s.log] == [(3, 3, "event: fault detected")]
    comp = s.systems[0].companion
    assert comp is not None and comp.last_event == "fault detected"
