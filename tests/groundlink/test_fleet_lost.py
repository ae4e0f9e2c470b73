"""The ground station decodes the lost-drone events of issue 13 (drone lost, rejoined, partial)."""

from __future__ import annotations

from companion.mavlink.dialect import mavlink2 as m
from companion.mavlink.names import KEY_LOST, KEY_REJOINED, Event
from groundlink.fleet import FleetReducer
from tests.groundlink.test_fleet import T0, Vehicle, event, feed, heartbeat


def test_lost_rejoined_and_partial_delivery_are_logged_with_the_drone() -> None:
    r = FleetReducer()
    feed(r, Vehicle(2), heartbeat(), T0)
    cc = Vehicle(2, 191)
    feed(r, cc, m.MAVLink_named_value_int_message(0, KEY_LOST.encode(), 1), T0)
    feed(r, cc, event(Event.DRONE_LOST), T0)
    feed(r, cc, m.MAVLink_named_value_int_message(0, KEY_REJOINED.encode(), 1), T0 + 1)
    feed(r, cc, event(Event.DRONE_REJOINED), T0 + 1)
    feed(r, cc, event(Event.DELIVERY_PARTIAL), T0 + 2)
    s = r.snapshot(T0 + 2)
    assert [(e.sysid, e.severity, e.text) for e in s.log] == [
        (2, 3, "drone 1 lost (companion silent)"),
        (2, 3, "event: drone lost"),
        (2, 6, "drone 1 rejoined"),
        (2, 6, "event: drone rejoined"),
        (2, 4, "event: delivery partial"),
    ]
    comp = s.systems[0].companion
    assert comp is not None and comp.last_event == "delivery partial"
    assert not comp.delivered
