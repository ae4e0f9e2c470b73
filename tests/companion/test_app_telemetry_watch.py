"""Requested telemetry that does not arrive is asked for again, then given up."""

from __future__ import annotations

from companion.app.telemetry_watch import TelemetryWatch


def test_a_message_that_did_not_come_is_re_requested_then_given_up() -> None:
    w = TelemetryWatch(retry_after_s=2.0, attempts=3)
    w.requested([(1, 2.0), (24, 2.0), (105, -1.0)], 0.0)  # -1: switched off, not awaited
    w.on_message(1)
    assert w.due(1.0) == []
    assert w.due(2.0) == [(24, 2.0)]
    assert w.due(3.0) == []
    assert w.due(4.0) == [(24, 2.0)]
    assert w.due(6.0) == [] and w.given_up == {24}
    assert w.re_requests == 2 and w.arrived == {1}


def test_a_refused_message_is_given_up_at_once_and_a_new_request_clears_it() -> None:
    w = TelemetryWatch()
    w.requested([(193, 2.0)], 0.0)
    w.on_refused(193)
    assert w.given_up == {193} and w.due(10.0) == []
    w.restart()
    w.requested([(193, 2.0)], 20.0)
    assert w.given_up == set()
    w.on_message(193)
    assert w.due(30.0) == [] and w.arrived == {193}
