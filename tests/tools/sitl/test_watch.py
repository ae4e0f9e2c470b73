"""The independent watcher: departure, landing, reboots, requests, from synthetic frames."""

from __future__ import annotations

from typing import Any

import pytest

from companion.mavlink.dialect import mavlink2 as M
from companion.mavlink.framing import Framer
from tools.sitl.watch import REQUEST_EVERY_S, WATCHED_MESSAGES, TruthWatcher

LAT, LON = 40.746922, -73.97122


class FakeCopter:
    """Frames as ArduCopter sends them (sysid 1, component 1)."""

    def __init__(self, sysid: int = 1) -> None:
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)

    def hb(self, armed: bool, mode: int = 4) -> bytes:
        base = 0x51 | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return bytes(self.mav.heartbeat_encode(2, 3, base, mode, 4).pack(self.mav))

    def pos(self, boot_s: float, rel_m: float, lat: float = LAT, lon: float = LON) -> bytes:
        m = self.mav.global_position_int_encode(
            int(boot_s * 1000), int(lat * 1e7), int(lon * 1e7), int((rel_m + 10) * 1000),
            int(rel_m * 1000), 500, 0, 0, 0,
        )  # fmt: skip
        return bytes(m.pack(self.mav))

    def landed(self, state: int) -> bytes:
        return bytes(self.mav.extended_sys_state_encode(0, state).pack(self.mav))

    def text(self, sev: int, text: str) -> bytes:
        return bytes(self.mav.statustext_encode(sev, text.encode()).pack(self.mav))


def _requested(frames: list[bytes]) -> list[int]:
    out = []
    for f in Framer().feed(b"".join(frames)):
        msg: Any = M.MAVLink(None).decode(bytearray(f.raw))
        assert msg.command == M.MAV_CMD_SET_MESSAGE_INTERVAL
        out.append(int(msg.param1))
    return out


def _fly(w: TruthWatcher, c: FakeCopter, *, land_lat: float, land_lon: float) -> None:
    w.feed(c.hb(False, 0) + c.pos(10.0, 0.0) + c.landed(1), 0.0)
    w.feed(c.hb(True) + c.pos(20.0, 0.3), 2.0)  # armed, still on the pad
    w.feed(c.landed(3) + c.pos(21.0, 1.5), 2.2)  # climbing: departed
    w.feed(c.landed(2) + c.pos(60.0, 30.0, (LAT + land_lat) / 2, (LON + land_lon) / 2), 10.0)
    w.feed(c.landed(4) + c.pos(150.0, 0.4, land_lat, land_lon), 28.0)
    w.feed(c.landed(1) + c.pos(152.0, 0.0, land_lat, land_lon), 28.4)
    w.feed(c.hb(False, 9) + c.pos(153.0, 0.0, land_lat, land_lon), 28.6)


def test_a_flight_from_departure_to_landing() -> None:
    w, c = TruthWatcher(), FakeCopter()
    _fly(w, c, land_lat=40.760989, land_lon=-73.973309)
    t = w.truth()
    assert len(t.flights) == 1
    f = t.flights[0]
    assert (f.departure_boot_s, f.departure_wall_s) == (21.0, 2.2)  # armed AND above 1 m
    assert (f.landed_boot_s, f.landed_wall_s) == (152.0, 28.4)
    assert (f.landed_lat_deg, f.landed_lon_deg) == pytest.approx((40.760989, -73.973309))
    assert t.max_rel_alt_m == pytest.approx(30.0)
    assert t.max_ground_speed_m_s == pytest.approx(5.0)
    assert (t.armed, t.mode) == (False, 9)


def test_armed_on_the_pad_is_not_a_departure() -> None:
    w, c = TruthWatcher(), FakeCopter()
    w.feed(c.hb(True, 0) + c.pos(30.0, 0.2), 1.0)
    w.feed(c.hb(False, 0) + c.pos(40.0, 0.1), 3.0)  # auto-disarmed
    assert w.truth().departure_boot_s is None and w.truth().flights == ()


def test_the_landing_position_follows_the_vehicle_while_it_rests() -> None:
    w, c = TruthWatcher(), FakeCopter()
    _fly(w, c, land_lat=LAT + 0.001, land_lon=LON)
    w.feed(c.pos(160.0, 0.0, LAT + 0.0011, LON), 30.0)  # slid after touchdown
    assert w.truth().flights[0].landed_lat_deg == pytest.approx(LAT + 0.0011)


def test_disarmed_low_without_extended_sys_state_counts_as_landed() -> None:
    w, c = TruthWatcher(), FakeCopter()
    w.feed(c.hb(True) + c.pos(20.0, 5.0), 1.0)
    w.feed(c.hb(False) + c.pos(80.0, 0.2), 9.0)
    assert w.truth().flights[0].landed_boot_s == 80.0


def test_requests_are_resent_until_each_message_arrives() -> None:
    w, c = TruthWatcher(), FakeCopter()
    w.connected(0.0)
    assert sorted(_requested(w.outgoing(0.0))) == sorted(WATCHED_MESSAGES)
    assert w.outgoing(0.5 * REQUEST_EVERY_S) == []  # rate-limited
    w.feed(c.pos(3.0, 0.0), 0.6)
    assert _requested(w.outgoing(REQUEST_EVERY_S)) == [M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE]
    w.feed(c.landed(1), 1.5)
    assert w.outgoing(3 * REQUEST_EVERY_S) == []


def test_a_reboot_is_counted_and_the_streams_asked_for_again() -> None:
    w, c = TruthWatcher(), FakeCopter()
    w.connected(0.0)
    w.outgoing(0.0)
    w.feed(c.pos(300.0, 0.0) + c.landed(1), 1.0)
    assert w.outgoing(2.0) == []
    w.feed(c.pos(3.3, 0.0), 3.0)  # time_boot_ms restarted
    assert w.truth().reboots == 1
    assert _requested(w.outgoing(4.0)) == [M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE]


def test_statustexts_are_kept_with_the_vehicle_time() -> None:
    w, c = TruthWatcher(), FakeCopter()
    w.feed(c.pos(5.0, 0.0) + c.text(2, "PreArm: Need 3D Fix"), 1.0)
    assert w.truth().texts == ((5.0, 2, "PreArm: Need 3D Fix"),)


def test_console_text_and_other_systems_are_dropped() -> None:
    w, c, other = TruthWatcher(), FakeCopter(), FakeCopter(sysid=2)
    banner = b"Init ArduCopter V4.0.0-dev (3bf5dfa)\n\nFree RAM: 131072\n"
    w.feed(banner + other.hb(True) + other.pos(9.0, 50.0) + c.hb(False, 0), 0.1)
    t = w.truth()
    assert t.bad_bytes == len(banner)
    assert (t.heartbeats, t.armed, t.last_boot_s) == (1, False, None)


def test_frames_split_across_reads_are_reassembled() -> None:
    w, c = TruthWatcher(), FakeCopter()
    data = c.hb(True) + c.pos(20.0, 2.0)
    for i in range(len(data)):
        w.feed(data[i : i + 1], 1.0)
    assert w.truth().departure_boot_s == 20.0


def test_adopts_the_first_autopilot_when_told_to() -> None:
    w, c = TruthWatcher(vehicle_sysid=0), FakeCopter(sysid=7)
    w.feed(c.hb(False) + c.pos(4.0, 0.0), 0.1)
    assert w.truth().last_boot_s == 4.0
