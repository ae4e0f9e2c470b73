"""A pymavlink-codec ground station for driving a sans-IO mock vehicle in memory."""

from __future__ import annotations

from typing import Any

from companion.core.skyway import SkywayNetwork, SkywayNode, offset_deg
from companion.mavlink.dialect import mavlink2
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World

M = mavlink2
HOME = (40.7580, -73.9855)


def small_network(pads: int = 1) -> SkywayNetwork:
    """Two nodes: node 0 at HOME, node 1 500 m north-east."""
    lat1, lon1 = offset_deg(HOME[0], HOME[1], 400.0, 300.0)
    return SkywayNetwork(
        nodes=(SkywayNode(0, HOME[0], HOME[1], pads), SkywayNode(1, lat1, lon1, pads)),
        segments=((0, 1, 500.0),),
    )


class Gcs:
    """Encodes commands as a GCS (sysid 255) and decodes what the vehicle sends."""

    def __init__(self, vehicle: Vehicle, sysid: int = 255, key: bytes | None = None) -> None:
        self.v = vehicle
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = 10**12
        self.t = 0.0
        self.received: list[Any] = []

    def send(self, msg: Any) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.v.receive(bytes(buf), self.t)

    def run(self, seconds: float, dt: float = 0.05) -> list[Any]:
        """Advance time, collecting decoded messages."""
        out: list[Any] = []
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = min(end, self.t + dt)
            for frame in self.v.datagrams_to_send(self.t):
                out.extend(self.mav.parse_buffer(frame) or [])
        self.received.extend(out)
        return out

    def command(self, command: int, *params: float, confirmation: int = 0) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(M.MAVLink_command_long_message(self.v.sysid, 1, command, confirmation, *p))
        return self.ack(command)

    def command_int(self, command: int, frame: int, p1: float, p2: float, p3: float,
                    p4: float, x: int, y: int, z: float) -> int:  # fmt: skip
        self.send(
            M.MAVLink_command_int_message(
                self.v.sysid, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z
            )
        )
        return self.ack(command)

    def guided(self) -> None:
        """ArduPilot: DO_SET_MODE GUIDED (4), as before a real ArduCopter takeoff; PX4: nothing."""
        if self.v.autopilot.value == "ardupilot":
            assert self.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED

    def ack(self, command: int) -> int:
        for m in self.run(0.1):
            if m.get_type() == "COMMAND_ACK" and m.command == command:
                return int(m.result)
        raise AssertionError(f"no COMMAND_ACK for {command}")

    def last(self, msg_type: str, msgs: list[Any] | None = None) -> Any:
        for m in reversed(msgs if msgs is not None else self.received):
            if m.get_type() == msg_type:
                return m
        raise AssertionError(f"no {msg_type} received")


def make_vehicle(**kw: Any) -> tuple[Vehicle, World]:
    """A strict vehicle at HOME; ready at once unless ``prearm_s`` is given (boot-time tests)."""
    kw.setdefault("prearm_s", 0.0)
    world = kw.pop("world", None) or World(small_network())
    cfg = VehicleConfig(sysid=kw.pop("sysid", 1), home_lat_deg=HOME[0], home_lon_deg=HOME[1], **kw)
    return Vehicle(cfg, world, epoch_unix_s=1.7e9), world
