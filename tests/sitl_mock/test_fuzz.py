"""Bad input is counted and dropped, never a crash: hypothesis drives the receive path."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.sitl_mock.helpers import Gcs, M, make_vehicle

_mav = M.MAVLink(None, srcSystem=255, srcComponent=190)


def _frame(msg: object) -> bytes:
    return bytes(msg.pack(_mav))  # type: ignore[attr-defined]


VALID = [
    _frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)),
    _frame(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)),
    _frame(M.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 30)),
    _frame(M.MAVLink_command_long_message(1, 1, 178, 0, 1, 12, -1, 0, 0, 0, 0)),
    _frame(
        M.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, -1, 1, 0, 0, 407600000, -739800000, 40)
    ),
    _frame(M.MAVLink_command_long_message(1, 1, 511, 0, 30, 20000, 0, 0, 0, 0, 0)),
    _frame(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 900.0, 9)),
    _frame(M.MAVLink_mission_count_message(1, 1, 3, 0)),
    _frame(M.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0)),
    _frame(M.MAVLink_set_position_target_global_int_message(0, 1, 1, 6, 0, 1, 2, 3.0, *[0.0] * 8)),
    _frame(M.MAVLink_timesync_message(0, 5)),
]

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([0.0, -1.0, -2.0, 1.0, 21196.0, 1e9, -1e9, math.nan, math.inf]),
)


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    base = bytearray(draw(st.sampled_from(VALID)))
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.integers(0, 3))
        if op == 0 and base:  # flip a byte
            i = draw(st.integers(0, len(base) - 1))
            base[i] ^= draw(st.integers(1, 255))
        elif op == 1:  # truncate
            base = base[: draw(st.integers(0, len(base)))]
        elif op == 2:  # append garbage or another frame
            base += draw(st.binary(max_size=20)) + draw(st.sampled_from(VALID))
        else:  # insert random bytes
            i = draw(st.integers(0, len(base)))
            base[i:i] = draw(st.binary(min_size=1, max_size=8))
    return bytes(base)


@st.composite
def commands(draw: st.DrawFn) -> bytes:
    cmd = draw(
        st.sampled_from([20, 21, 22, 176, 178, 192, 300, 400, 410, 420, 511, 512, 520, 9999])
    )
    params = [draw(floats) for _ in range(7)]
    if draw(st.booleans()):
        msg = M.MAVLink_command_long_message(1, 1, cmd, draw(st.integers(0, 255)), *params)
    else:
        x, y = draw(st.integers(-(2**31), 2**31 - 1)), draw(st.integers(-(2**31), 2**31 - 1))
        frame = draw(st.integers(0, 21))
        msg = M.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, *params[:4], x, y, params[6])
    return _frame(msg)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(st.binary(max_size=300), mutated(), commands()), max_size=12))
def test_receive_never_crashes(datagrams: list[bytes]) -> None:
    v, _ = make_vehicle()
    t = 0.0
    for d in datagrams:
        t += 0.3
        v.receive(d, t)
        v.datagrams_to_send(t)
    s = v.stats
    assert s.handler_errors == 0
    assert s.datagrams_in == len(datagrams)
    # still alive: telemetry keeps flowing and a clean command is still answered
    gcs = Gcs(v)
    gcs.t = t
    assert gcs.run(1.5)
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == 0


def test_bad_input_is_counted_by_kind() -> None:
    v, _ = make_vehicle()
    good = VALID[1]
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(_frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    unknown[7:10] = (77777).to_bytes(3, "little")  # an id no dialect defines
    other = _frame(M.MAVLink_command_long_message(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for i, d in enumerate([b"\x00\x01garbage", bytes(bad_crc), good[:7], bytes(unknown), other]):
        v.receive(d, 0.1 * i)
    s = v.stats
    assert s.bad_frames >= 2  # garbage prefix + CRC
    assert s.truncated == 1
    assert s.unknown_msgid == 1
    assert s.other_target == 1
    assert not v.armed
