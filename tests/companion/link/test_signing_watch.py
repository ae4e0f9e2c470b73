"""Signing mistakes give one line each within 5 s (the sans-IO mock with and without keys, and
two endpoints in memory), not silent timeouts; the core logs and forwards them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, MavlinkEndpoint
from companion.link.health import LinkEstablished
from companion.link.notices import SigningIssue, SigningProblem
from companion.mavlink.dialect import mavlink2
from tests.companion.link.helpers import EPOCH_UNIX_S, SIGN_KEY_HEX, FakeVehicle

vehicle_mod = pytest.importorskip("sitl_mock.vehicle")
world_mod = pytest.importorskip("sitl_mock.world")
skyway = pytest.importorskip("companion.core.skyway")

KEY_A = bytes(range(32))
KEY_B = bytes(range(1, 33))
MOCK = ("127.0.0.1", 14540)


def _problems(events: list[Any]) -> list[SigningProblem]:
    return [e for e in events if isinstance(e, SigningProblem)]


def _fly(vehicle_key: bytes | None, our_key: bytes | None, seconds: float) -> list[Any]:
    """The sans-IO mock and an endpoint exchanging datagrams for ``seconds``; all events."""
    world = world_mod.World(skyway.default_network())
    veh = vehicle_mod.Vehicle(
        vehicle_mod.VehicleConfig(sysid=3, sign_key=vehicle_key, prearm_s=0.0),
        world,
        epoch_unix_s=EPOCH_UNIX_S,
    )
    ep = MavlinkEndpoint(
        EndpointConfig(
            vehicle_sysid=3,
            sign_key_hex=our_key.hex() if our_key else None,
            signing_epoch_unix_s=EPOCH_UNIX_S,
        )
    )
    events: list[Any] = []
    t = 0.0
    while t < seconds:
        t = round(t + 0.05, 6)
        for d in veh.datagrams_to_send(t):
            events += ep.feed(d, t, source=MOCK)
        events += ep.handle_timer(t)
        for d in ep.datagrams_to_send(t):
            veh.receive(d, t, src="companion")
    return events


def test_wrong_key_is_told_within_5_s() -> None:
    events = _fly(KEY_A, KEY_B, 5.0)
    probs = _problems(events)
    assert [p.issue for p in probs] == [SigningIssue.WRONG_KEY]
    line = probs[0].line
    assert line.startswith("vehicle frames fail the signature check (wrong key? ")
    assert "frames rejected from 127.0.0.1:14540)" in line
    assert probs[0].at_s <= 5.0
    assert not any(isinstance(e, LinkEstablished) for e in events)


def test_vehicle_signs_but_no_key_here() -> None:
    events = _fly(KEY_A, None, 3.0)
    probs = _problems(events)
    assert [p.line for p in probs] == [
        "the vehicle signs its frames but no sign key is configured (swarm.sign_key)"
    ]
    assert any(isinstance(e, LinkEstablished) for e in events)  # its frames are accepted


def test_we_sign_but_the_vehicle_has_no_key() -> None:
    probs = _problems(_fly(None, KEY_A, 5.0))
    assert [p.issue for p in probs] == [SigningIssue.VEHICLE_UNSIGNED]
    assert "lacks the key" in probs[0].line and "swarm.sign_key" in probs[0].line


@pytest.mark.parametrize("key", [None, KEY_A])
def test_matching_configuration_is_quiet(key: bytes | None) -> None:
    events = _fly(key, key, 8.0)
    assert _problems(events) == []
    assert any(isinstance(e, LinkEstablished) for e in events)


def test_a_flood_of_bad_signatures_while_the_link_is_up_is_counted_not_told() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, sign_key_hex=SIGN_KEY_HEX, telemetry=()))
    real = FakeVehicle(sysid=1, key_hex=SIGN_KEY_HEX)
    forger = FakeVehicle(sysid=1, key_hex="ff" * 32)
    events = ep.feed(real.heartbeat(), 0.0, source=MOCK)
    for i in range(2000):
        t = i * 0.001
        events += ep.feed(forger.heartbeat(), t, source=("10.0.0.9", 9999))
        if i % 500 == 0:
            events += ep.feed(real.heartbeat(), t, source=MOCK)
    assert ep.stats.bad_signature == 2000
    assert _problems(events) == [] and ep.health.up


def test_unanswered_commands_with_an_unsigned_vehicle_suggest_it_lacks_the_key() -> None:
    cfg = EndpointConfig(
        vehicle_sysid=1, sign_key_hex=SIGN_KEY_HEX, allow_unsigned=True, telemetry=()
    )
    ep = MavlinkEndpoint(cfg)
    veh = FakeVehicle(sysid=1)  # unsigned, and it never answers (drops our signed commands)
    events: list[Any] = []
    t = 0.0
    for n in range(1, 4):
        ep.send_command(cmds.arm(), t)
        while t < 60.0 and sum(isinstance(e, cmds.CommandFailed) for e in events) < n:
            t = round(t + 0.5, 6)
            events += ep.feed(veh.heartbeat(), t, source=MOCK)
            events += ep.handle_timer(t)
    assert sum(isinstance(e, cmds.CommandFailed) for e in events) == 3
    probs = _problems(events)
    assert [p.issue for p in probs] == [SigningIssue.COMMANDS_UNANSWERED]
    assert "commands timed out" in probs[0].line


def test_the_core_logs_a_signing_problem_and_tells_the_ground(tmp_path: Path) -> None:
    from tests.companion.core_rig import Rig

    rig = Rig(tmp_path)
    line = "vehicle frames fail the signature check (wrong key? 3 frames rejected from x:1)"
    rig.core.on_link(SigningProblem(SigningIssue.WRONG_KEY, line, 1.0))
    assert any(line in s for s in rig.lines)
    texts = []
    for frame in rig.core.gcs_out:
        mav = mavlink2.MAVLink(None)
        for m in mav.parse_buffer(frame) or []:
            texts.append(m)
    assert any(m.get_type() == "STATUSTEXT" and b"signing" in bytes(m.text, "ascii") for m in texts)
    assert any(m.get_type() == "NAMED_VALUE_INT" and m.value == 16 for m in texts)
