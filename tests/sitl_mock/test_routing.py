"""Answers go to the link the request came from; telemetry and notices go to every link."""

from __future__ import annotations

import asyncio
import socket
from typing import Any

from sitl_mock.routing import Outgoing
from sitl_mock.vehicle import Vehicle
from tests.sitl_mock.helpers import M, make_vehicle
from tests.sitl_mock.swarm_fixture import running_swarm


def _frame(msg: Any, sysid: int = 255) -> bytes:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    return bytes(msg.pack(mav))


def _decode(outs: list[Outgoing]) -> list[tuple[str, object]]:
    mav = M.MAVLink(None, srcSystem=254, srcComponent=1)
    got: list[tuple[str, object]] = []
    for o in outs:
        for m in mav.parse_buffer(o.data) or []:
            got.append((m.get_type(), o.to))
    return got


def _request(v: Vehicle, link: str, t: float) -> list[tuple[str, object]]:
    cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    v.receive(_frame(cmd), t, src=link)
    read = M.MAVLink_param_request_read_message(1, 1, b"RTL_ALT", -1)
    v.receive(_frame(read), t, src=link)
    return _decode(v.addressed_to_send(t))


def test_ack_and_answers_go_to_the_requesting_link_only() -> None:
    v, _ = make_vehicle()
    v.addressed_to_send(1.0)
    got = _request(v, "gcs-b", 1.0)
    answers = {name: to for name, to in got}
    assert answers["COMMAND_ACK"] == "gcs-b"
    assert answers["AUTOPILOT_VERSION"] == "gcs-b"
    assert answers["PARAM_VALUE"] == "gcs-b"
    telemetry = _decode(v.addressed_to_send(3.0))
    assert {to for name, to in telemetry if name == "HEARTBEAT"} == {None}


def test_a_changed_parameter_is_announced_on_every_link() -> None:
    v, _ = make_vehicle()
    setm = M.MAVLink_param_set_message(1, 1, b"RTL_ALT", 4000.0, M.MAV_PARAM_TYPE_INT32)
    v.receive(_frame(setm), 0.1, src="gcs-a")
    assert ("PARAM_VALUE", None) in _decode(v.addressed_to_send(0.1))


def test_no_source_means_every_link() -> None:
    v, _ = make_vehicle()
    cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    v.receive(_frame(cmd), 0.1)
    assert ("COMMAND_ACK", None) in _decode(v.addressed_to_send(0.1))


async def _udp_ack_routing() -> tuple[int, int, int, int]:
    async with running_swarm(count=1, speedup=5.0) as swarm:
        port = swarm.endpoints[0].local_port
        socks = []
        for _ in range(2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            socks.append(s)
        a = socks[0]
        loop = asyncio.get_running_loop()
        ping = M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        for s in socks:  # both links known to the vehicle (they get telemetry)
            s.sendto(_frame(ping), ("127.0.0.1", port))
        cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, *[0] * 6)
        a.sendto(_frame(cmd), ("127.0.0.1", port))
        counts = {0: [0, 0], 1: [0, 0]}  # per socket: ACKs, HEARTBEATs
        mav = M.MAVLink(None, srcSystem=254, srcComponent=1)
        deadline = loop.time() + 5.0
        while loop.time() < deadline and min(c[1] for c in counts.values()) < 2:
            for i, s in enumerate(socks):
                try:
                    data = s.recv(4096)
                except BlockingIOError:
                    continue
                for m in mav.parse_buffer(data) or []:
                    if m.get_type() == "COMMAND_ACK":
                        counts[i][0] += 1
                    elif m.get_type() == "HEARTBEAT":
                        counts[i][1] += 1
            await asyncio.sleep(0.01)
        for s in socks:
            s.close()
        return counts[0][0], counts[1][0], counts[0][1], counts[1][1]


def test_udp_edge_sends_the_ack_to_the_sender_and_telemetry_to_both() -> None:
    acks_a, acks_b, hb_a, hb_b = asyncio.run(_udp_ack_routing())
    assert (acks_a, acks_b) == (1, 0)
    assert hb_a >= 2 and hb_b >= 2


def test_two_senders_each_get_only_their_own_acks() -> None:
    v, _ = make_vehicle()
    v.addressed_to_send(1.0)
    acks: dict[object, list[int]] = {"gcs-a": [], "gcs-b": []}
    mav = M.MAVLink(None, srcSystem=254, srcComponent=1)
    for i in range(20):  # interleaved: A asks for AUTOPILOT_VERSION, B for the home position
        t = 1.0 + 0.05 * i
        link, msgid = ("gcs-a", 148) if i % 2 == 0 else ("gcs-b", 242)
        cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, msgid, *[0] * 6)
        v.receive(_frame(cmd), t, src=link)
        for o in v.addressed_to_send(t):
            for m in mav.parse_buffer(o.data) or []:
                if m.get_type() == "COMMAND_ACK":
                    assert o.to in acks, f"an ACK for {o.to!r}"
                    acks[o.to].append(int(m.command))
    assert len(acks["gcs-a"]) == 10 and len(acks["gcs-b"]) == 10
