"""Command sender: MAVSDK-style retries and COMMAND_ACK handling, end to end through the codec."""

from __future__ import annotations

import math
from typing import Any

import pytest

from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, MavlinkEndpoint
from companion.mavlink.connection import EndpointError, parse_endpoint
from tests.companion.link.helpers import FakeVehicle


def _setup() -> tuple[MavlinkEndpoint, FakeVehicle]:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    ep.feed(veh.heartbeat(), 0.0)
    ep.datagrams_to_send(0.0)
    return ep, veh


def _commands(veh: FakeVehicle, data: list[bytes]) -> list[Any]:
    return [m for m in veh.decode(data) if m.get_type() in ("COMMAND_LONG", "COMMAND_INT")]


def _run(
    ep: MavlinkEndpoint, veh: FakeVehicle, until_s: float, start_s: float = 0.0
) -> tuple[list[Any], list[Any]]:
    """Advance the endpoint timers to ``until_s``; returns (commands sent, events)."""
    sent: list[Any] = []
    events: list[Any] = []
    t = start_s
    while t < until_s:
        events += ep.handle_timer(t)
        sent += _commands(veh, ep.datagrams_to_send(t))
        t = round(t + 0.05, 6)
    return sent, events


def test_builders() -> None:
    s = cmds.change_speed(12.5)
    assert s.command == 178 and s.params[:3] == (1.0, 12.5, -1.0)
    r = cmds.reposition(10.0, 20.0, 30.0)
    assert r.command == 192 and r.use_int and r.int_xy() == (100000000, 200000000)
    assert cmds.land().command == 21 and math.isnan(cmds.land().params[4])
    assert cmds.arm().params[0] == 1.0 and cmds.disarm().params[0] == 0.0
    assert cmds.takeoff(20.0).params[6] == 20.0
    mi = cmds.set_message_interval(147, 2.0)
    assert mi.command == 511 and mi.params[:2] == (147.0, 500000.0)
    assert cmds.set_message_interval(147, 0).params[1] == -1.0
    assert cmds.request_message(148).params[0] == 148.0
    with pytest.raises(ValueError):
        cmds.takeoff(-1.0)
    with pytest.raises(ValueError):
        cmds.reposition(95.0, 0.0, 10.0)


def test_timeout_retries_three_times_with_confirmation_then_fails() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.change_speed(8.0), 0.0)
    first = _commands(veh, ep.datagrams_to_send(0.0))
    sent, events = _run(ep, veh, 3.0)
    allsent = first + sent
    assert [m.confirmation for m in allsent] == [0, 1, 2, 3]
    assert all(m.command == 178 and m.param2 == 8.0 for m in allsent)
    failed = [e for e in events if isinstance(e, cmds.CommandFailed)]
    assert len(failed) == 1
    assert failed[0].attempts == 4 and failed[0].result is None
    assert "DO_CHANGE_SPEED" in failed[0].message and "no COMMAND_ACK" in failed[0].message
    assert isinstance(failed[0].as_error(), cmds.CommandFailedError)


def test_accepted_after_one_retry() -> None:
    ep, veh = _setup()
    h = ep.send_command(cmds.arm(), 0.0)
    ep.datagrams_to_send(0.0)  # lost
    sent, _ = _run(ep, veh, 0.6)
    assert [m.confirmation for m in sent] == [1]
    events = ep.feed(veh.ack(400, 0), 0.6)
    acc = [e for e in events if isinstance(e, cmds.CommandAccepted)]
    assert len(acc) == 1 and acc[0].handle == h and acc[0].attempts == 2
    sent, events = _run(ep, veh, 3.0, 0.6)
    assert sent == [] and not any(isinstance(e, cmds.CommandFailed) for e in events)


@pytest.mark.parametrize(("result", "word"), [(2, "DENIED"), (3, "UNSUPPORTED"), (4, "FAILED")])
def test_refusals_fail_at_once(result: int, word: str) -> None:
    ep, veh = _setup()
    ep.send_command(cmds.takeoff(10.0), 0.0)
    ep.datagrams_to_send(0.0)
    events = ep.feed(veh.ack(22, result), 0.1)
    failed = [e for e in events if isinstance(e, cmds.CommandFailed)]
    assert len(failed) == 1 and failed[0].result == result
    assert word in failed[0].message and "attempt" in failed[0].message
    sent, _ = _run(ep, veh, 2.0, 0.1)
    assert sent == []  # no retry after a refusal


def test_in_progress_keeps_waiting_without_resending() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.takeoff(10.0), 0.0)
    ep.datagrams_to_send(0.0)
    events = ep.feed(veh.ack(22, 5, 40), 0.2)
    prog = [e for e in events if isinstance(e, cmds.CommandProgress)]
    assert prog and prog[0].progress_pct == 40
    sent, events = _run(ep, veh, 2.5, 0.2)
    assert sent == [] and not any(isinstance(e, cmds.CommandFailed) for e in events)
    events = ep.feed(veh.ack(22, 0), 2.5)
    assert any(isinstance(e, cmds.CommandAccepted) for e in events)


def test_in_progress_then_silence_fails() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.takeoff(10.0), 0.0)
    ep.datagrams_to_send(0.0)
    ep.feed(veh.ack(22, 5, 10), 0.1)
    _, events = _run(ep, veh, 4.0, 0.1)
    failed = [e for e in events if isinstance(e, cmds.CommandFailed)]
    assert len(failed) == 1 and "IN_PROGRESS" in failed[0].message


def test_same_command_id_is_serialised_and_supersede_drops_queued() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.change_speed(5.0), 0.0)
    ep.send_command(cmds.change_speed(6.0), 0.0)
    ep.send_command(cmds.change_speed(7.0), 0.0, supersede=True)
    first = _commands(veh, ep.datagrams_to_send(0.0))
    assert [m.param2 for m in first] == [5.0]
    ep.feed(veh.ack(178, 0), 0.1)
    nxt = _commands(veh, ep.datagrams_to_send(0.1))
    assert [m.param2 for m in nxt] == [7.0]


def test_command_long_only_switches_encoding() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.reposition(1.0, 2.0, 3.0), 0.0)
    assert [m.get_type() for m in _commands(veh, ep.datagrams_to_send(0.0))] == ["COMMAND_INT"]
    ep.feed(veh.ack(192, 7), 0.1)
    again = _commands(veh, ep.datagrams_to_send(0.1))
    assert [m.get_type() for m in again] == ["COMMAND_LONG"]
    assert again[0].param5 == 1.0


def test_ack_for_other_target_is_ignored() -> None:
    ep, veh = _setup()
    ep.send_command(cmds.arm(), 0.0)
    ep.datagrams_to_send(0.0)
    other = veh.pack(veh.mav.command_ack_encode(400, 0, 0, 0, 1, 190))  # for component 190
    events = ep.feed(other, 0.1)
    assert not any(isinstance(e, cmds.CommandAccepted) for e in events)


def test_parse_endpoints() -> None:
    e = parse_endpoint("udpin:0.0.0.0:14540")
    assert e.scheme == "udpin" and e.port == 14540 and e.is_datagram
    assert parse_endpoint("udpout:127.0.0.1:14550").scheme == "udpout"
    assert parse_endpoint("udp://:14540").host == "0.0.0.0"
    t = parse_endpoint("tcp:localhost:5760")
    assert t.scheme == "tcp" and not t.is_datagram
    s = parse_endpoint("serial:/dev/ttyUSB0:921600")
    assert s.device == "/dev/ttyUSB0" and s.baud == 921600
    assert str(parse_endpoint("udpin:127.0.0.1:0")) == "udpin:127.0.0.1:0"
    bad_strings = ["14540", "foo:1.2.3.4:5", "udpout:1.2.3.4", "udpout:h:99999", "tcp::5760"]
    for bad in [*bad_strings, "udpout:h:x"]:
        with pytest.raises(EndpointError):
            parse_endpoint(bad)
