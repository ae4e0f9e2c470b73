"""The sans-IO MAVLink endpoint: identity, heartbeats, decoding, garbage, signing, link loss."""

from __future__ import annotations

import random
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.link import commands as cmds
from companion.link.codec import (
    COMPANION_COMPONENT_ID,
    EndpointConfig,
    MavlinkEndpoint,
    MessageReceived,
)
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from companion.mavlink.dialect import mavlink2
from tests.companion.link.helpers import EPOCH_UNIX_S, SIGN_KEY_HEX, FakeVehicle


def _messages(events: list[Any], mtype: str | None = None) -> list[Any]:
    return [
        e.message
        for e in events
        if isinstance(e, MessageReceived) and (mtype is None or e.type == mtype)
    ]


def test_identity_and_heartbeat_rate() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=3, telemetry=()))
    veh = FakeVehicle(sysid=3)
    sent: list[bytes] = []
    t = 0.0
    while t < 10.0:
        sent += ep.datagrams_to_send(t)
        t += 0.1
    hbs = [m for m in veh.decode(sent) if m.get_type() == "HEARTBEAT"]
    assert len(hbs) == 10  # 1 Hz over 10 s
    hb = hbs[0]
    assert hb.type == 18  # MAV_TYPE_ONBOARD_CONTROLLER
    assert hb.get_srcSystem() == 3
    assert hb.get_srcComponent() == COMPANION_COMPONENT_ID == 191


def test_get_timer_points_at_next_heartbeat() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    ep.datagrams_to_send(5.0)
    assert ep.get_timer() == 6.0


def test_adopts_vehicle_sysid_and_requests_telemetry() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=0))
    veh = FakeVehicle(sysid=7)
    events = ep.feed(veh.heartbeat(), 0.0)
    assert any(isinstance(e, LinkEstablished) and e.sysid == 7 for e in events)
    assert ep.sysid == 7
    out = veh.decode(ep.datagrams_to_send(0.0))
    intervals = [m for m in out if m.get_type() == "COMMAND_LONG" and m.command == 511]
    # one command id in flight at a time, like MAVSDK: the first interval request goes out now
    assert len(intervals) == 1 and intervals[0].target_system == 7
    n = len(ep.config.telemetry)
    got = 1
    t = 0.0
    while got < n:
        ep.feed(veh.ack(511, 0), t)
        t += 0.01
        got += len(
            [m for m in veh.decode(ep.datagrams_to_send(t)) if m.get_type() == "COMMAND_LONG"]
        )
    assert got == n


def test_decodes_messages_and_drops_other_systems_and_echoes() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    other = FakeVehicle(2)
    echo = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    data = veh.heartbeat() + veh.battery(55) + other.battery(10)
    events = ep.feed(data, 0.0)
    batt = _messages(events, "BATTERY_STATUS")
    assert [b.battery_remaining for b in batt] == [55]
    assert ep.stats.other_system == 1
    ep.feed(b"".join(echo.datagrams_to_send(0.0)), 0.1)
    assert ep.stats.echoes == 1


def test_garbage_byte_by_byte_stream_recovers_as_pymavlink() -> None:
    rng = random.Random(7)
    veh = FakeVehicle(1)
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    stream = bytearray()
    n_frames = 60
    for i in range(n_frames):
        # garbage that includes start-of-frame markers to provoke false starts
        n_garbage = rng.randint(0, 30)
        stream += bytes(rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(n_garbage))
        stream += veh.battery(i % 100)
    stream += bytes([0xFD, 0xFF, 0x00])  # a false start at the very end
    events: list[Any] = []
    for i, b in enumerate(stream):
        events += ep.feed(bytes([b]), i * 1e-4, datagram=False)
    events += ep.feed(bytes(600), 1.0, datagram=False)
    # pymavlink's robust parser, fed the same bytes one at a time, keeps the same frames
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    expected = []
    for b in bytes(stream) + bytes(600):
        m = mav.parse_char(bytes([b]))
        while m is not None:
            if m.get_type() == "BATTERY_STATUS":
                expected.append(m.battery_remaining)
            m = mav.parse_char(b"")
    pcts = [m.battery_remaining for m in _messages(events, "BATTERY_STATUS")]
    assert pcts == expected
    assert pcts  # (a false start swallows the frames it claims, as in pymavlink)
    assert ep.stats.skipped_bytes > 0


def test_garbage_without_false_starts_keeps_every_frame() -> None:
    rng = random.Random(3)
    veh = FakeVehicle(1)
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    stream = bytearray()
    for i in range(40):
        stream += bytes(rng.choice(range(0xF0)) for _ in range(rng.randint(0, 30)))
        stream += veh.battery(i)
    events: list[Any] = []
    for k in range(0, len(stream), 7):  # a stream read in 7-byte pieces
        events += ep.feed(bytes(stream[k : k + 7]), k * 1e-4, datagram=False)
    assert [m.battery_remaining for m in _messages(events, "BATTERY_STATUS")] == list(range(40))


def test_random_datagrams_never_crash() -> None:
    rng = random.Random(1)
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    good = veh.battery(42)
    n_ok = 0
    for i in range(2000):
        kind = i % 4
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
        elif kind == 1:
            data = good[: rng.randint(0, len(good) - 1)]  # truncated
        elif kind == 2:
            buf = bytearray(good)
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)  # bit flip
            data = bytes(buf)
        else:
            data = good
        n_ok += len(_messages(ep.feed(data, i * 0.001), "BATTERY_STATUS"))
    assert n_ok >= 500  # every intact datagram (flips of the seq byte still decode)
    assert ep.stats.bad_frames > 0


def test_link_lost_after_3s_and_recovered_with_gap() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    events: list[Any] = []
    t = 0.0
    while t <= 5.0:
        events += ep.feed(veh.heartbeat(), t)
        events += ep.handle_timer(t)
        t += 1.0
    # silence from 5.0: link lost at 8.0
    while t < 11.0:
        events += ep.handle_timer(t)
        timer = ep.get_timer()
        assert timer is not None
        t = min(t + 0.25, 11.0)
    lost = [e for e in events if isinstance(e, LinkLost)]
    assert len(lost) == 1 and lost[0].last_heartbeat_s == 5.0 and lost[0].at_s >= 8.0
    assert not ep.health.up
    events = ep.feed(veh.heartbeat(), 11.0)
    rec = [e for e in events if isinstance(e, LinkRecovered)]
    assert len(rec) == 1
    assert rec[0].gap.start_s == 5.0 and rec[0].gap.end_s == 11.0
    assert ep.health.gaps == [rec[0].gap]


def test_sequence_loss_percentage() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    frames = [veh.battery() for _ in range(200)]
    for i, f in enumerate(frames):
        if i % 4 != 3:  # drop 25 %
            ep.feed(f, i * 0.01)
    snap = ep.snapshot(2.0)
    assert 24.0 <= snap.loss_pct <= 26.0


def test_signing_round_trip_and_rejects_forged_unsigned_and_replayed() -> None:
    cfg = EndpointConfig(
        vehicle_sysid=1, sign_key_hex=SIGN_KEY_HEX, signing_epoch_unix_s=EPOCH_UNIX_S, telemetry=()
    )
    ep = MavlinkEndpoint(cfg)
    veh = FakeVehicle(1, key_hex=SIGN_KEY_HEX)
    hb = veh.heartbeat()
    assert len(_messages(ep.feed(hb, 0.0), "HEARTBEAT")) == 1
    assert _messages(ep.feed(hb, 0.1)) == []  # replayed signature timestamp
    assert ep.stats.replayed_signature == 1
    forged = bytearray(veh.battery())
    forged[-1] ^= 0xFF
    assert _messages(ep.feed(bytes(forged), 0.2)) == []
    assert ep.stats.bad_signature == 1
    unsigned = FakeVehicle(1)
    assert _messages(ep.feed(unsigned.battery(), 0.3)) == []
    assert ep.stats.unsigned_rejected == 1
    # a good frame after the forgeries still gets in (the forgery did not poison the window)
    assert len(_messages(ep.feed(veh.battery(33), 0.4), "BATTERY_STATUS")) == 1
    # what we send is signed and verifies at the vehicle
    out = veh.decode(ep.datagrams_to_send(1.0))
    assert out and out[0].get_type() == "HEARTBEAT"
    assert veh.rx.signing.goodsig_count >= 1 and veh.rx.signing.badsig_count == 0


def test_named_value_and_statustext() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=2, telemetry=()))
    veh = FakeVehicle(2)
    ep.send_named_value_float("TTF", 123.5, 0.0)
    ep.send_statustext("speed 12 m/s: DLS 0.4")
    msgs = veh.decode(ep.datagrams_to_send(0.0))
    nvf = [m for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"]
    st = [m for m in msgs if m.get_type() == "STATUSTEXT"]
    assert nvf[0].name == "TTF" and abs(nvf[0].value - 123.5) < 1e-6
    assert st[0].text == "speed 12 m/s: DLS 0.4"


def test_command_int_for_reposition() -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    ep.feed(veh.heartbeat(), 0.0)
    ep.send_command(cmds.reposition(-35.3632621, 149.1652374, 30.0, speed_m_s=8.0), 0.0)
    msgs = [m for m in veh.decode(ep.datagrams_to_send(0.0)) if m.get_type() == "COMMAND_INT"]
    assert len(msgs) == 1
    m = msgs[0]
    assert m.command == 192 and m.x == -353632621 and m.y == 1491652374 and m.z == 30.0
    assert m.param1 == 8.0 and m.target_system == 1


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=400), max_size=8), st.booleans())
def test_fuzz_feed_never_raises(chunks: list[bytes], datagram: bool) -> None:
    ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, telemetry=()))
    veh = FakeVehicle(1)
    good = veh.battery(12)
    t = 0.0
    for c in chunks:
        ep.feed(c, t, datagram=datagram)
        t += 0.01
    # a valid frame after any garbage is still decoded (datagram mode drops partial state)
    events = ep.feed(good, t + 0.01, datagram=True)
    assert [m.battery_remaining for m in _messages(events, "BATTERY_STATUS")] == [12]
