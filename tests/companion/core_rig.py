"""A CompanionCore with an in-memory vehicle link, fed autopilot messages by hand (readiness,
reboot and conformance tests)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from companion.app.core import CompanionCore
from companion.config import loads_config
from companion.link.codec import EndpointConfig, MessageReceived
from companion.mavlink.dialect import decode_frame
from companion.mavlink.dialect import mavlink2 as M
from companion.sim.swarm import SimVehicleLink
from groundlink.tlog import StreamParser
from tests.companion import mavmsgs as mm
from tests.companion._app_harness import swarm_toml


class Rig:
    """One companion core (drone 1 of 2) with an in-memory vehicle link, fed by hand."""

    def __init__(self, tmp: Path) -> None:
        toml = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp, predictor="model")
        # the hand-fed vehicle does not answer the parameter protocol: no envelope to read
        toml = toml.replace("[request]", 'envelope = "config"\n[request]', 1)
        self.lines: list[str] = []
        self.core = CompanionCore(loads_config(toml), 1, say=self.lines.append)
        self.core.gcs_enabled = True
        self.now_s = 0.0
        self.link = SimVehicleLink(EndpointConfig(vehicle_sysid=1), lambda: self.now_s)
        self.core.link = self.link

    def feed(self, *msgs: Any) -> None:
        for m in msgs:
            self.core.on_link(MessageReceived(m, 1, 1, self.now_s))

    def tick(self, dt_s: float = 0.1) -> None:
        self.now_s += dt_s
        self.core.tick(self.now_s)

    def position(self) -> Any:
        return mm.wire(
            M.MAVLink_global_position_int_message(
                int(self.now_s * 1000) + 1000, 407580000, -739855000, 0, 0, 0, 0, 0, 0
            )
        )

    def good(self, autopilot: int = M.MAV_AUTOPILOT_ARDUPILOTMEGA) -> list[Any]:
        return [
            mm.heartbeat(autopilot=autopilot),
            mm.wire(
                M.MAVLink_sys_status_message(
                    mm.SENSORS, mm.SENSORS, mm.SENSORS, 0, 16000, 0, 100, 0, 0, 0, 0, 0, 0
                )
            ),
            mm.gps(),
            mm.ekf(),
            mm.landed(),
            self.position(),
        ]

    @property
    def status(self) -> Any:
        return self.core.statuses[1]

    def ground(self) -> tuple[list[int], list[str]]:
        """(EVENT codes, STATUSTEXTs) sent to the ground station since the last call."""
        events, texts = [], []
        for f in StreamParser().feed(b"".join(self.core.gcs_out), 0):
            msg = decode_frame(f.raw)
            if msg.get_type() == "NAMED_VALUE_INT":
                events.append(int(msg.value))
            elif msg.get_type() == "STATUSTEXT":
                texts.append(str(msg.text))
        self.core.gcs_out.clear()
        return events, texts

    def sent_intervals(self) -> list[int]:
        """Message ids asked for with SET_MESSAGE_INTERVAL on the vehicle link."""
        out = []
        for data in self.link.endpoint.datagrams_to_send(self.now_s):
            for f in StreamParser().feed(data, 0):
                msg = decode_frame(f.raw)
                if msg.get_type() == "COMMAND_LONG" and msg.command == 511:
                    out.append(int(msg.param1))
        return out
