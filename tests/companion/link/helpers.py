"""A tiny scripted vehicle built directly on pymavlink, to talk to the companion endpoint."""

from __future__ import annotations

from typing import Any

from companion.mavlink.dialect import mavlink2

SIGN_KEY_HEX = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"
EPOCH_UNIX_S = 1.7e9


class FakeVehicle:
    """Encodes vehicle frames and decodes what the companion sends."""

    def __init__(self, sysid: int = 1, key_hex: str | None = None) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.rx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.rx.robust_parsing = True
        if key_hex:
            key = bytes.fromhex(key_hex)
            for m in (self.mav, self.rx):
                m.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((EPOCH_UNIX_S - 1420070400.0) * 1e5)

    def pack(self, msg: Any) -> bytes:
        data = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def heartbeat(self) -> bytes:
        return self.pack(
            self.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_QUADROTOR,
                mavlink2.MAV_AUTOPILOT_PX4,
                mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                0,
                mavlink2.MAV_STATE_STANDBY,
            )
        )

    def battery(self, pct: int = 80) -> bytes:
        return self.pack(
            self.mav.battery_status_encode(0, 0, 0, 2500, [16000] + [65535] * 9, 1200, 100, -1, pct)
        )

    def ack(self, command: int, result: int, progress: int = 0) -> bytes:
        return self.pack(self.mav.command_ack_encode(command, result, progress, 0, 1, 191))

    def decode(self, datagrams: list[bytes]) -> list[Any]:
        out: list[Any] = []
        for d in datagrams:
            msgs = self.rx.parse_buffer(d) or []
            out.extend(m for m in msgs if m.get_type() != "BAD_DATA")
        return out
