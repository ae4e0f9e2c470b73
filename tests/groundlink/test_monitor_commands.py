"""RTL / LAND from the ground view: the pure CommandSender, against the in-memory mock vehicle,
and the live edge over loopback UDP."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from companion.mavlink.dialect import decode_frame
from companion.mavlink.dialect import mavlink2 as m
from groundlink.fleet import FleetReducer
from groundlink.link import open_link, parse_endpoint
from groundlink.monitor.commands import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    CommandSender,
)
from groundlink.monitor.live import LiveCommander, pump
from groundlink.tlog import Frame, StreamParser
from sitl_mock.vehicle import Phase, Vehicle
from tests.sitl_mock.helpers import Gcs, make_vehicle


def _frames(raw: bytes) -> list[Frame]:
    return list(StreamParser().feed(raw, 0))


def _ack(sysid: int, command: int, result: int, target: int = 255) -> Frame:
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=1)
    raw = bytes(m.MAVLink_command_ack_message(command, result, 0, 0, target, 190).pack(mav))
    return _frames(raw)[0]


def test_command_long_from_the_gcs_identity_to_the_autopilot() -> None:
    sender = CommandSender()
    out = sender.request(3, MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0)
    (frame,) = _frames(out.data)
    msg = decode_frame(frame.raw)
    assert (frame.sysid, frame.compid) == (255, 190)
    assert (msg.target_system, msg.target_component) == (3, 1)
    assert (msg.command, msg.confirmation) == (20, 0)
    assert out.sysid == 3 and sender.pending == ((3, 20),)


def test_retries_are_bounded_and_count_confirmation() -> None:
    sender = CommandSender(timeout_s=1.0, retries=3)
    sender.request(2, MAV_CMD_NAV_LAND, 0.0)
    confirmations = []
    for t in (0.5, 1.0, 2.0, 3.0):
        retries, done = sender.poll(t)
        assert done == []
        confirmations += [decode_frame(_frames(o.data)[0].raw).confirmation for o in retries]
    assert confirmations == [1, 2, 3]
    retries, done = sender.poll(4.0)
    assert retries == []
    assert [(d.sysid, d.result, d.attempts) for d in done] == [(2, None, 4)]
    assert done[0].text == "LAND to sys 2: no answer after 4 attempts"
    assert sender.pending == ()


def test_ack_matching_ignores_other_systems_commands_and_targets() -> None:
    sender = CommandSender()
    sender.request(2, MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0)
    assert sender.on_frame(_ack(3, 20, 0), 0.1) == []  # another vehicle
    assert sender.on_frame(_ack(2, 21, 0), 0.1) == []  # another command
    assert sender.on_frame(_ack(2, 20, 0, target=42), 0.1) == []  # another GCS's command
    assert sender.on_frame(_ack(2, 20, 5), 0.1) == []  # in progress: wait, no retries
    assert sender.poll(5.0) == ([], [])
    (done,) = sender.on_frame(_ack(2, 20, 4), 5.1)
    assert (done.result, done.accepted, done.text) == (4, False, "RTL to sys 2: failed")


def _to_reducer(v: Vehicle, gcs: Gcs, seconds: float, parser: StreamParser,
                reducer: FleetReducer, sender: CommandSender) -> list[Any]:  # fmt: skip
    outcomes = []
    end = gcs.t + seconds
    while gcs.t < end - 1e-9:
        gcs.t += 0.05
        for datagram in v.datagrams_to_send(gcs.t):
            for frame in parser.feed(datagram, int(gcs.t * 1e6)):
                reducer.apply(frame, gcs.t)
                outcomes += sender.on_frame(frame, gcs.t)
        retries, done = sender.poll(gcs.t)
        outcomes += done
        for out in retries:
            v.receive(out.data, gcs.t)
    return outcomes


@pytest.mark.parametrize(
    ("command", "mode"), [(MAV_CMD_NAV_RETURN_TO_LAUNCH, "RTL"), (MAV_CMD_NAV_LAND, "LAND")]
)
def test_mock_vehicle_accepts_rtl_and_land_and_changes_mode(command: int, mode: str) -> None:
    v, _ = make_vehicle(sysid=4)
    gcs = Gcs(v)
    gcs.guided()  # ArduCopter takes off in GUIDED only
    assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_ACCEPTED
    assert gcs.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20) == m.MAV_RESULT_ACCEPTED
    gcs.run(18.0)
    assert v.phase is Phase.AIRBORNE
    reducer, parser, sender = FleetReducer(), StreamParser(), CommandSender()
    _to_reducer(v, gcs, 1.5, parser, reducer, sender)
    assert reducer.snapshot(gcs.t).systems[0].mode != mode
    v.receive(sender.request(4, command, gcs.t).data, gcs.t)
    outcomes = _to_reducer(v, gcs, 2.0, parser, reducer, sender)
    assert [(o.sysid, o.name, o.accepted, o.attempts) for o in outcomes] == [(4, mode, True, 1)]
    assert reducer.snapshot(gcs.t).systems[0].mode == mode


def test_mock_vehicle_on_the_ground_refuses_rtl() -> None:
    v, _ = make_vehicle(sysid=4)
    gcs = Gcs(v)
    reducer, parser, sender = FleetReducer(), StreamParser(), CommandSender()
    v.receive(sender.request(4, MAV_CMD_NAV_RETURN_TO_LAUNCH, gcs.t).data, gcs.t)
    outcomes = _to_reducer(v, gcs, 1.0, parser, reducer, sender)
    assert [o.text for o in outcomes] == ["RTL to sys 4: failed"]


async def test_live_commander_sends_to_the_address_the_vehicle_was_heard_from() -> None:
    """Two vehicles and sys 2's companion (component 191) on their own UDP ports talk to one
    monitor port; RTL for sys 2 reaches only sys 2's autopilot (not its companion)."""
    monitor = await open_link(parse_endpoint("udpin:127.0.0.1:0"))
    host, port = monitor.local_address
    vehicles = {}
    for sysid in (1, 2):
        link = await open_link(parse_endpoint(f"udpout:{host}:{port}"))
        vehicles[sysid] = (link, m.MAVLink(None, srcSystem=sysid, srcComponent=1))
    companion = await open_link(parse_endpoint(f"udpout:{host}:{port}"))
    companion_mav = m.MAVLink(None, srcSystem=2, srcComponent=191)
    reducer = FleetReducer()
    commander = LiveCommander(monitor, reducer, CommandSender(timeout_s=5.0))
    stop = asyncio.Event()
    task = asyncio.create_task(pump(monitor, reducer, stop=stop, observers=(commander.on_frame,)))
    try:
        for link, mav in vehicles.values():
            link.send(bytes(m.MAVLink_heartbeat_message(2, 3, 129, 3, 4, 3).pack(mav)))
        for _ in range(100):
            if all(monitor.address_of(s) is not None for s in (1, 2)):
                break
            await asyncio.sleep(0.02)
        companion.send(bytes(m.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3).pack(companion_mav)))
        for _ in range(100):
            if monitor.address_of(2, 191) != monitor.address_of(2, 1):
                break
            await asyncio.sleep(0.02)
        assert monitor.address_of(2, 191) != monitor.address_of(2, 1)
        commander.request(2, MAV_CMD_NAV_RETURN_TO_LAUNCH)
        link2, mav2 = vehicles[2]
        got = await link2.recv(5.0)
        assert got is not None
        cmd = decode_frame(_frames(got)[0].raw)
        assert (cmd.get_type(), cmd.target_system, cmd.command) == ("COMMAND_LONG", 2, 20)
        assert await vehicles[1][0].recv(0.2) is None  # sys 1 got nothing
        assert await companion.recv(0.01) is None  # nor did sys 2's companion
        link2.send(bytes(m.MAVLink_command_ack_message(20, 0, 0, 0, 255, 190).pack(mav2)))
        for _ in range(100):
            if any("accepted" in e.text for e in reducer.snapshot(0.0).log):
                break
            await asyncio.sleep(0.02)
        texts = [(e.source, e.sysid, e.text) for e in reducer.snapshot(0.0).log]
        assert ("gcs", 2, "RTL sent to sys 2") in texts
        assert ("gcs", 2, "RTL to sys 2: accepted") in texts
    finally:
        stop.set()
        await task
        await monitor.close()
        await companion.close()
        for link, _ in vehicles.values():
            await link.close()


def test_command_to_an_unheard_system_is_logged_not_sent() -> None:
    async def run() -> list[str]:
        monitor = await open_link(parse_endpoint("udpin:127.0.0.1:0"))
        reducer = FleetReducer()
        try:
            LiveCommander(monitor, reducer).request(9, MAV_CMD_NAV_LAND)
        finally:
            await monitor.close()
        return [e.text for e in reducer.snapshot(0.0).log]

    assert asyncio.run(run()) == ["LAND not sent: sys 9 has not been heard"]
