"""The envelope in the companion status: round trip, older bodies, malformed ones."""

from __future__ import annotations

import json

import pytest

from companion.app.protocol import ProtocolError, Status, decode_status, encode_status
from companion.core.envelope import Envelope


def test_status_carries_the_envelope_and_older_bodies_still_decode() -> None:
    env = Envelope(5.0, 2.5, 1.5, 1.0, 3300.0, 11.4, "ArduPilot params WPNAV_SPEED=500")
    s = Status(2, 0, "idle", 100.0, True, 12.0, envelope=env)
    assert decode_status(encode_status(s)) == s
    old = json.loads(encode_status(s))
    del old["envelope"]  # a companion from before issue 17
    assert decode_status(json.dumps(old).encode()).envelope is None
    newer = json.loads(encode_status(s))
    newer["envelope"]["max_speed_gust_m_s"] = 3.0  # a newer companion's field: ignored
    assert decode_status(json.dumps(newer).encode()).envelope == env


@pytest.mark.parametrize("bad", [[5.0], {"max_speed_m_s": "fast"}, {"climb_m_s": -1.0}])
def test_a_malformed_envelope_is_a_protocol_error(bad: object) -> None:
    body = json.loads(encode_status(Status(2, 0, "idle", 100.0, True, 12.0)))
    body["envelope"] = bad
    with pytest.raises(ProtocolError, match="bad status"):
        decode_status(json.dumps(body).encode())
