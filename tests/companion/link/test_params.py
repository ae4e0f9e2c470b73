"""The sans-IO parameter client against in-memory fake autopilots (both encodings)."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

import pytest

from companion.link.params import (
    ParamClient,
    ParamFailed,
    ParamReceived,
    ParamSetDone,
    decode_value,
    encode_value,
)
from companion.mavlink.dialect import mavlink2 as M

REAL32, INT8, INT16, INT32 = (
    M.MAV_PARAM_TYPE_REAL32,
    M.MAV_PARAM_TYPE_INT8,
    M.MAV_PARAM_TYPE_INT16,
    M.MAV_PARAM_TYPE_INT32,
)


@dataclass
class FakeAutopilot:
    """Answers PARAM_REQUEST_READ / PARAM_SET like ArduPilot (C cast) or PX4 (bytewise).

    ``drop`` replies are lost first; ``clamp`` maps a name to the largest value it accepts
    (a set above it is answered with the clamped value); ``wrong_type`` answers a name with
    that param_type instead of its own."""

    params: dict[str, tuple[float, int]]
    bytewise: bool
    sysid: int = 1
    drop: int = 0
    clamp: dict[str, float] = field(default_factory=dict)
    wrong_type: dict[str, int] = field(default_factory=dict)
    requests: int = 0
    sets: int = 0

    def answer(self, m: Any) -> list[Any]:
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
        name = name.rstrip("\x00")
        if m.get_type() == "PARAM_SET":
            self.sets += 1
            value, ptype = self.params[name]
            new = decode_value(m.param_value, ptype, bytewise=self.bytewise)
            self.params[name] = (min(new, self.clamp.get(name, new)), ptype)
        else:
            self.requests += 1
        if name not in self.params:
            return []
        if self.drop > 0:
            self.drop -= 1
            return []
        value, ptype = self.params[name]
        ptype = self.wrong_type.get(name, ptype)
        wire = encode_value(value, ptype, bytewise=self.bytewise) if ptype in (
            REAL32, INT8, INT16, INT32) else value  # fmt: skip
        return [M.MAVLink_param_value_message(name.encode(), wire, ptype, 100, 0)]


def run(c: ParamClient, ap: FakeAutopilot, t0: float = 0.0, until_s: float = 10.0) -> list[Any]:
    """Exchange until the client is idle (bounded: simulated 0.1 s steps)."""
    events: list[Any] = []
    t = t0
    while t <= until_s:
        for out in c.take_outgoing():
            for reply in ap.answer(out):
                events += c.on_message(reply, ap.sysid, 1, t)
        events += c.poll(t)
        if not c.busy and not c.take_outgoing():
            break
        t += 0.1
    return events


ARDU = {
    "WPNAV_SPEED": (500.0, REAL32),
    "BATT_CAPACITY": (3300.0, INT32),
    "SYSID_THISMAV": (1.0, INT16),
}
PX4 = {"MPC_XY_VEL_MAX": (12.0, REAL32), "BAT1_N_CELLS": (4.0, INT32), "NAV_DLL_ACT": (2, INT32)}


def test_ardupilot_c_cast_values_are_read_typed() -> None:
    ap = FakeAutopilot(dict(ARDU), bytewise=False)
    c = ParamClient(1, bytewise=False)
    c.read(ARDU, 0.0)
    events = run(c, ap)
    assert c.values == {"WPNAV_SPEED": 500.0, "BATT_CAPACITY": 3300.0, "SYSID_THISMAV": 1.0}
    assert {e.name: e.param_type for e in events} == {n: t for n, (_, t) in ARDU.items()}


def test_px4_bytewise_integers_are_decoded_from_the_float_bytes() -> None:
    ap = FakeAutopilot(dict(PX4), bytewise=True)
    c = ParamClient(1, bytewise=True)
    c.read(PX4, 0.0)
    run(c, ap)
    assert c.values == {"MPC_XY_VEL_MAX": 12.0, "BAT1_N_CELLS": 4.0, "NAV_DLL_ACT": 2.0}
    # read with the other encoding, the same bytes mean nonsense: the encoding matters
    wire = encode_value(4, INT32, bytewise=True)
    assert wire != 4.0 and struct.pack("<f", wire) == b"\x04\x00\x00\x00"


def test_lost_replies_are_retried_then_given_up() -> None:
    ap = FakeAutopilot(dict(ARDU), bytewise=False, drop=2)
    c = ParamClient(1, timeout_s=1.0, retries=3)
    c.read(["WPNAV_SPEED"], 0.0)
    events = run(c, ap)
    assert [type(e) for e in events] == [ParamReceived]
    assert ap.requests == 3 and c.counters.retries == 2
    silent = FakeAutopilot({}, bytewise=False)
    c2 = ParamClient(1, timeout_s=1.0, retries=2)
    c2.read(["WPNAV_SPEED"], 0.0)
    events = run(c2, silent)
    assert events == [ParamFailed("WPNAV_SPEED", "no PARAM_VALUE after 3 tries")]
    assert silent.requests == 3 and not c2.busy


def test_wrong_types_and_other_senders_are_dropped_and_counted() -> None:
    ap = FakeAutopilot(dict(ARDU), bytewise=False, wrong_type={"WPNAV_SPEED": 8})  # INT64
    c = ParamClient(1, timeout_s=1.0, retries=1)
    c.read(["WPNAV_SPEED"], 0.0)
    events = run(c, ap)
    assert c.counters.bad_type == 2 and "WPNAV_SPEED" not in c.values
    assert isinstance(events[-1], ParamFailed)
    # a non-integer float for an INT16 under C cast is a bad value, not a number to round
    c3 = ParamClient(1)
    c3.read(["SYSID_THISMAV"], 0.0)
    bad = M.MAVLink_param_value_message(b"SYSID_THISMAV", 1.5, INT16, 1, 0)
    assert c3.on_message(bad, 1, 1, 0.1) == [] and c3.counters.bad_value == 1
    nan = M.MAVLink_param_value_message(b"SYSID_THISMAV", float("nan"), REAL32, 1, 0)
    assert c3.on_message(nan, 1, 1, 0.1) == [] and c3.counters.bad_value == 2
    other = M.MAVLink_param_value_message(b"SYSID_THISMAV", 1.0, INT16, 1, 0)
    assert c3.on_message(other, 7, 1, 0.2) == [] and c3.counters.other_sender == 1
    assert c3.on_message(other, 1, 1, 0.2) == [ParamReceived("SYSID_THISMAV", 1.0, INT16)]


def test_unsolicited_and_unwanted_param_values() -> None:
    c = ParamClient(1)
    boot = M.MAVLink_param_value_message(b"RTL_ALT", 1500.0, INT16, 1, 0)
    assert c.on_message(boot, 1, 1, 0.0) == []  # not asked for
    c.read(["WPNAV_SPEED"], 0.0)
    full16 = M.MAVLink_param_value_message(b"WPNAV_SPEED", 700.0, REAL32, 1, 0)
    assert c.on_message(full16, 1, 1, 0.1) == [ParamReceived("WPNAV_SPEED", 700.0, REAL32)]
    # a later broadcast of a changed value keeps it current
    c.on_message(M.MAVLink_param_value_message(b"WPNAV_SPEED", 900.0, REAL32, 1, 0), 1, 1, 1.0)
    assert c.values["WPNAV_SPEED"] == 900.0


@pytest.mark.parametrize("bytewise", [False, True])
def test_set_is_confirmed_by_read_back(bytewise: bool) -> None:
    params = {"WPNAV_SPEED": (500.0, REAL32), "BAT1_N_CELLS": (4.0, INT32)}
    ap = FakeAutopilot(params, bytewise=bytewise)
    c = ParamClient(1, bytewise=bytewise)
    c.set("WPNAV_SPEED", 1500.0, 0.0)  # type unknown: read first, then PARAM_SET
    c.set("BAT1_N_CELLS", 6.0, 0.0)
    events = run(c, ap)
    done = [e for e in events if isinstance(e, ParamSetDone)]
    assert sorted(done, key=lambda e: e.name) == [
        ParamSetDone("BAT1_N_CELLS", 6.0, 6.0, True),
        ParamSetDone("WPNAV_SPEED", 1500.0, 1500.0, True),
    ]
    assert ap.params["BAT1_N_CELLS"] == (6.0, INT32) and ap.sets == 2


def test_a_clamped_or_lost_set_is_reported() -> None:
    speed = {"WPNAV_SPEED": (500.0, REAL32)}
    ap = FakeAutopilot(dict(speed), bytewise=False, clamp={"WPNAV_SPEED": 1000})
    c = ParamClient(1)
    c.read(["WPNAV_SPEED"], 0.0)
    run(c, ap)
    c.set("WPNAV_SPEED", 2000.0, 1.0)
    events = run(c, ap, t0=1.0)
    assert events == [ParamSetDone("WPNAV_SPEED", 2000.0, 1000.0, False)]
    mute = FakeAutopilot({"WPNAV_SPEED": (500.0, REAL32)}, bytewise=False, drop=99)
    c.set("WPNAV_SPEED", 1500.0, 20.0)
    events = run(c, mute, t0=20.0, until_s=40.0)
    assert events == [
        ParamFailed("WPNAV_SPEED", "no PARAM_SET read-back after 4 tries", setting=1500.0)
    ]
    assert mute.sets == 4


def test_bad_names_and_values_are_refused_at_once() -> None:
    c = ParamClient(1)
    with pytest.raises(ValueError, match="1-16"):
        c.read(["A_NAME_LONGER_THAN_16"], 0.0)
    with pytest.raises(ValueError, match="cannot set"):
        c.set("WPNAV_SPEED", float("inf"), 0.0)
    with pytest.raises(ValueError, match="outside"):
        encode_value(300, INT8, bytewise=False)
