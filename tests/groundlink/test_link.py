"""Connection strings and the UDP transport on loopback."""

from __future__ import annotations

import asyncio
import contextlib
import os
import tty
from pathlib import Path

import pytest

from companion.io.serial_port import SerialPortError
from groundlink.link import Endpoint, EndpointError, open_link, parse_endpoint


def test_parse_endpoint() -> None:
    assert parse_endpoint("udpin:0.0.0.0:14550") == Endpoint("udpin", "0.0.0.0", 14550)
    assert parse_endpoint("udpout:127.0.0.1:14551") == Endpoint("udpout", "127.0.0.1", 14551)
    assert parse_endpoint("udp:127.0.0.1:0") == Endpoint("udpin", "127.0.0.1", 0)
    assert parse_endpoint("tcp:localhost:5760").scheme == "tcp"
    assert str(parse_endpoint("tcpin:127.0.0.1:0")) == "tcpin:127.0.0.1:0"


@pytest.mark.parametrize(
    "text", ["", "udpin", "udpin:1.2.3.4", "serial:/dev/tty:0", "udpout::1", "udpin:h:x",
             "udpin:h:70000", "udpout:h:0"],
)  # fmt: skip
def test_bad_endpoints(text: str) -> None:
    with pytest.raises(EndpointError):
        parse_endpoint(text)


async def test_udp_round_trip() -> None:
    server = await open_link(parse_endpoint("udpin:127.0.0.1:0"))
    host, port = server.local_address
    client = await open_link(parse_endpoint(f"udpout:{host}:{port}"))
    try:
        client.send(b"hello")
        assert await server.recv(2.0) == b"hello"
        server.send(b"back")  # udpin replies to the last sender
        assert await client.recv(2.0) == b"back"
        assert await server.recv(0.05) is None
    finally:
        await client.close()
        await server.close()


async def test_tcp_round_trip() -> None:
    server = await open_link(parse_endpoint("tcpin:127.0.0.1:0"))
    host, port = server.local_address
    client = await open_link(parse_endpoint(f"tcp:{host}:{port}"))
    try:
        client.send(b"abc")
        await client.drain()
        assert await server.recv(2.0) == b"abc"
    finally:
        await client.close()
        await server.close()
        await asyncio.sleep(0)


async def test_serial_round_trip_over_a_pty(tmp_path: Path) -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    try:
        link = await open_link(parse_endpoint(f"{os.ttyname(slave)},57600"))
        try:
            assert link.local_address == (os.ttyname(slave), 57600)
            os.write(master, b"\xfd" + bytes(20))
            assert await link.recv(5.0) == b"\xfd" + bytes(20)
            link.send(b"\xfeabc")
            got = b""
            for _ in range(500):
                with contextlib.suppress(BlockingIOError):
                    got += os.read(master, 100)
                if got:
                    break
                await asyncio.sleep(0.01)
            assert got == b"\xfeabc" and link.sent_bytes == 4
        finally:
            await link.close()
    finally:
        os.close(master)
        os.close(slave)
    with pytest.raises(SerialPortError, match="not found"):
        await open_link(parse_endpoint(f"serial:{tmp_path / 'none'}:57600"))


def test_a_second_address_for_a_fresh_system_does_not_take_its_commands() -> None:
    from groundlink.link import HOLD_S, Link, parse_endpoint

    link = Link(parse_endpoint("udpin:127.0.0.1:0"))
    vehicle, spoofer = ("127.0.0.1", 14550), ("127.0.0.1", 40000)
    link.note_system(3, 1, vehicle, 0.0)
    for i in range(100):
        link.note_system(3, 1, spoofer, 0.01 * i)
    link.note_system(3, 1, vehicle, 1.0)
    assert link.address_of(3) == vehicle and link.conflicts == {(3, 1): 100}
    link.note_system(3, 1, spoofer, 1.0 + HOLD_S)  # the vehicle went silent: it moved
    assert link.address_of(3) == spoofer
