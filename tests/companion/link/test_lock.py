"""The vehicle lock: a spoofer with the vehicle's system id on another address is dropped,
counted and reported; commands go to the locked vehicle; the lock follows a vehicle that
moved after a link loss; other systems on a router hub are not spoofing."""

from __future__ import annotations

from typing import Any

from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, MavlinkEndpoint, MessageReceived
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from companion.link.lock import MAX_SOURCE_LINES, SUMMARY_EVERY_S
from companion.link.notices import VehicleSpoofed
from companion.mavlink.dialect import mavlink2
from tests.companion.link.helpers import FakeVehicle

VEHICLE = ("10.0.0.3", 14550)
ATTACKER = ("10.0.0.66", 40000)


def _spoofs(events: list[Any]) -> list[VehicleSpoofed]:
    return [e for e in events if isinstance(e, VehicleSpoofed)]


def _ack(veh: FakeVehicle, command: int) -> bytes:
    return veh.pack(veh.mav.command_ack_encode(command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, 3, 191))


def _command_longs(veh: FakeVehicle, out: list[bytes]) -> list[Any]:
    return [m for m in veh.decode(out) if m.get_type() == "COMMAND_LONG"]


def test_spoofer_is_dropped_counted_and_commands_go_to_the_vehicle() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=()))
    real, fake = FakeVehicle(sysid=3), FakeVehicle(sysid=3)
    events = ep.feed(real.heartbeat(), 0.0, source=VEHICLE)
    assert any(isinstance(e, LinkEstablished) for e in events)
    accepted_from_fake = 0
    t = 0.0
    for i in range(20_000):  # 20,000 HEARTBEATs over 40 s, the vehicle's own at 1 Hz
        t = i * 0.002
        if i % 500 == 0 and i:
            events += ep.feed(real.heartbeat(), t, source=VEHICLE)
        got = ep.feed(fake.heartbeat(), t, source=ATTACKER)
        accepted_from_fake += sum(isinstance(e, MessageReceived) for e in got)
        events += got
    events += ep.handle_timer(t + 0.5)
    assert accepted_from_fake == 0
    assert ep.stats.spoofed == 20_000
    assert ep.health.up and ep.destination == VEHICLE
    assert not any(isinstance(e, LinkLost) for e in events)
    spoofs = _spoofs(events)
    firsts = [s for s in spoofs if s.first]
    assert len(firsts) == 1 and firsts[0].source == "10.0.0.66:40000"
    assert "10.0.0.3:14550" in firsts[0].line and "system 3" in firsts[0].line
    # rate-limited: one summary per period, together accounting for every other frame
    summaries = [s for s in spoofs if not s.first]
    assert 3 <= len(summaries) <= int(t / SUMMARY_EVERY_S) + 1
    assert sum(s.frames for s in summaries) + 1 <= 20_000
    # a command goes out for the locked vehicle; the attacker's ACK is not taken
    h = ep.send_command(cmds.arm(), t + 1.0)
    assert _command_longs(real, ep.datagrams_to_send(t + 1.0))
    arm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    fake_ack = ep.feed(_ack(fake, arm), t + 1.1, source=ATTACKER)
    assert not any(isinstance(e, cmds.CommandAccepted) for e in fake_ack)
    real_ack = ep.feed(_ack(real, arm), t + 1.2, source=VEHICLE)
    assert any(isinstance(e, cmds.CommandAccepted) and e.handle == h for e in real_ack)


def test_a_vehicle_that_moved_is_reacquired_after_the_loss_timeout() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=()))
    veh = FakeVehicle(sysid=3)
    ep.feed(veh.heartbeat(), 0.0, source=VEHICLE)
    moved = ("10.0.0.77", 14550)  # a new DHCP lease
    events = ep.feed(veh.heartbeat(), 1.0, source=moved)
    assert ep.stats.spoofed == 1 and ep.destination == VEHICLE  # not before the loss
    events += ep.handle_timer(3.0)
    assert any(isinstance(e, LinkLost) for e in events)
    assert not ep.lock.is_locked and ep.destination == VEHICLE  # keeps sending there meanwhile
    events = ep.feed(veh.heartbeat(), 3.5, source=moved)
    assert any(isinstance(e, LinkRecovered) for e in events)
    assert ep.destination == moved and ep.health.up
    ep.feed(veh.heartbeat(), 4.0, source=VEHICLE)  # the old address is now the stranger
    assert ep.stats.spoofed == 2


def test_other_systems_on_a_router_hub_are_not_spoofing() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=(), accept_other_systems=True))
    router = ("127.0.0.1", 5760)
    ep.feed(FakeVehicle(sysid=3).heartbeat(), 0.0, source=router)
    other = ep.feed(FakeVehicle(sysid=4).heartbeat(), 0.1, source=router)
    assert ep.stats.spoofed == 0
    assert any(isinstance(e, MessageReceived) and e.sysid == 4 for e in other)
    assert ep.health.vehicle_sysid == 3 and ep.destination == router


def test_byte_stream_locks_on_sysid_and_component() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=()))
    veh = FakeVehicle(sysid=3)
    ep.feed(veh.heartbeat(), 0.0, datagram=False)
    second = FakeVehicle(sysid=3)
    second.mav.srcComponent = 2  # another "autopilot" of system 3 on the same wire
    events = ep.feed(second.heartbeat(), 0.1, datagram=False)
    assert ep.stats.spoofed == 1
    assert _spoofs(events)[0].source == "component 2 on the link"
    camera = FakeVehicle(sysid=3)
    camera.mav.srcComponent = 100  # the vehicle's camera: not an autopilot heartbeat
    got = ep.feed(camera.battery(), 0.2, datagram=False)
    assert any(isinstance(e, MessageReceived) and e.compid == 100 for e in got)
    assert ep.stats.spoofed == 1


def test_new_source_lines_are_bounded_when_the_attacker_rotates_ports() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=()))
    real, fake = FakeVehicle(sysid=3), FakeVehicle(sysid=3)
    ep.feed(real.heartbeat(), 0.0, source=VEHICLE)
    events: list[Any] = []
    for port in range(1000):
        events += ep.feed(fake.heartbeat(), 0.5, source=("10.0.0.66", 20000 + port))
    events += ep.handle_timer(0.5 + SUMMARY_EVERY_S)
    firsts = [s for s in _spoofs(events) if s.first]
    assert len(firsts) == MAX_SOURCE_LINES
    summary = [s for s in _spoofs(events) if not s.first]
    assert summary and summary[0].frames == 1000 - MAX_SOURCE_LINES
    assert "sources" in summary[0].source


def test_adopt_mode_locks_the_first_autopilot() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=0, telemetry=()))
    ep.feed(FakeVehicle(sysid=7).heartbeat(), 0.0, source=VEHICLE)
    ep.feed(FakeVehicle(sysid=7).heartbeat(), 0.1, source=ATTACKER)
    assert ep.sysid == 7 and ep.destination == VEHICLE and ep.stats.spoofed == 1
