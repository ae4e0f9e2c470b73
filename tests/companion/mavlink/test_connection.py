"""The connection-string grammar: every MAVProxy / MAVSDK form of the table, and the errors."""

from __future__ import annotations

import pytest

from companion.mavlink.connection import DEFAULT_BAUD, Endpoint, EndpointError, parse_endpoint

TABLE = [
    ("udpin:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550)),
    ("udp:127.0.0.1:14550", Endpoint("udpin", "127.0.0.1", 14550)),
    ("udp://:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("udp://192.168.1.5:14540", Endpoint("udpin", "192.168.1.5", 14540)),
    ("udpin://0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("UDPIN:127.0.0.1:0", Endpoint("udpin", "127.0.0.1", 0)),
    ("udpin:[::1]:14550", Endpoint("udpin", "::1", 14550)),
    ("udpout:10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550)),
    ("udpout://10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550)),
    ("udpbcast:10.0.0.255:14550", Endpoint("udpout", "10.0.0.255", 14550)),
    ("tcp:localhost:5760", Endpoint("tcp", "localhost", 5760)),
    ("tcp://localhost:5760", Endpoint("tcp", "localhost", 5760)),
    ("tcpout://localhost:5760", Endpoint("tcp", "localhost", 5760)),
    ("tcpin:0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760)),
    ("tcpin://:0", Endpoint("tcpin", "0.0.0.0", 0)),
    ("serial:/dev/ttyUSB0:921600", Endpoint("serial", "", 0, "/dev/ttyUSB0", 921600)),
    ("serial:/dev/ttyUSB0", Endpoint("serial", "", 0, "/dev/ttyUSB0", DEFAULT_BAUD)),
    ("serial:///dev/ttyACM0:115200", Endpoint("serial", "", 0, "/dev/ttyACM0", 115200)),
    ("serial://COM4:57600", Endpoint("serial", "", 0, "COM4", 57600)),
    ("/dev/ttyUSB0,57600", Endpoint("serial", "", 0, "/dev/ttyUSB0", 57600)),
    ("/dev/serial/by-id/ap", Endpoint("serial", "", 0, "/dev/serial/by-id/ap", DEFAULT_BAUD)),
    ("COM3,57600", Endpoint("serial", "", 0, "COM3", 57600)),
    ("com12", Endpoint("serial", "", 0, "com12", DEFAULT_BAUD)),
    ("  udpin:0.0.0.0:14550 ", Endpoint("udpin", "0.0.0.0", 14550)),
]  # fmt: skip


@pytest.mark.parametrize(("text", "expected"), TABLE)
def test_every_documented_form(text: str, expected: Endpoint) -> None:
    assert parse_endpoint(text) == expected


@pytest.mark.parametrize(("text", "_"), TABLE)
def test_str_round_trips(text: str, _: Endpoint) -> None:
    ep = parse_endpoint(text)
    assert parse_endpoint(str(ep)) == ep


def test_kinds() -> None:
    assert parse_endpoint("udpout:h:1").is_datagram
    assert not parse_endpoint("tcp:h:1").is_datagram
    assert not parse_endpoint("/dev/ttyS0").is_datagram
    assert parse_endpoint("tcpin:h:1").is_listening
    assert not parse_endpoint("udpout:h:1").is_listening


ERRORS = [
    ("", "empty"),
    ("14540", "needs a scheme"),
    ("localhost", "needs a scheme"),
    ("foo:1.2.3.4:5", "unknown scheme 'foo'"),
    ("udpout:1.2.3.4", "needs HOST:PORT"),
    ("udpout::14550", "needs a host"),
    ("tcp::5760", "needs a host"),
    ("udpout:h:x", "bad port 'x'"),
    ("udpout:h:99999", "out of range 1..65535"),
    ("udpin:h:70000", "out of range 0..65535"),
    ("udpout:h:0", "out of range 1..65535"),
    ("tcp:h:0", "out of range 1..65535"),
    ("udpin:h:-1", "out of range"),
    ("serial:", "needs a device"),
    ("serial:/dev/ttyUSB0:0", "baud rate must be positive"),
    ("serial:/dev/ttyUSB0:-5", "baud rate must be positive"),
    ("/dev/ttyUSB0,fast", "bad baud rate 'fast'"),
    ("COM3,", "bad baud rate") ,
]  # fmt: skip


@pytest.mark.parametrize(("text", "reason"), ERRORS)
def test_errors_name_the_problem_in_one_line(text: str, reason: str) -> None:
    with pytest.raises(EndpointError) as info:
        parse_endpoint(text)
    message = str(info.value)
    assert reason in message
    assert "\n" not in message
