"""The companion's link core flies the project's mock vehicle (both sans-IO, in memory)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from companion.app.flow import ardupilot as ap
from companion.link import commands as cmds
from companion.link.codec import EndpointConfig, MavlinkEndpoint, MessageReceived
from companion.link.health import LinkEstablished

vehicle_mod = pytest.importorskip("sitl_mock.vehicle")
world_mod = pytest.importorskip("sitl_mock.world")
skyway = pytest.importorskip("companion.core.skyway")

KEY = bytes(range(32))
EPOCH = 1.7e9


class Harness:
    def __init__(self, signed: bool) -> None:
        world = world_mod.World(skyway.default_network())
        # ready at once: this is about the link; the pre-arm period is tests/conformance's
        vcfg = vehicle_mod.VehicleConfig(sysid=3, sign_key=KEY if signed else None, prearm_s=0.0)
        self.vehicle = vehicle_mod.Vehicle(vcfg, world, epoch_unix_s=EPOCH)
        self.ep = MavlinkEndpoint(
            EndpointConfig(
                vehicle_sysid=0,  # adopt the vehicle's id
                sign_key_hex=KEY.hex() if signed else None,
                signing_epoch_unix_s=EPOCH,
            )
        )
        self.t = 0.0
        self.events: list[Any] = []

    def run(self, until: Callable[[], bool], max_s: float = 60.0, dt: float = 0.05) -> None:
        end = self.t + max_s
        while self.t < end:
            self.t = round(self.t + dt, 6)
            self.vehicle.step(self.t)
            for d in self.vehicle.datagrams_to_send(self.t):
                self.events += self.ep.feed(d, self.t)
            self.events += self.ep.handle_timer(self.t)
            for d in self.ep.datagrams_to_send(self.t):
                self.vehicle.receive(d, self.t)
            if until():
                return
        raise AssertionError(f"condition not met within {max_s} s simulated")

    def command(self, spec: cmds.CommandSpec) -> cmds.CommandEvent:
        h = self.ep.send_command(spec, self.t)
        done: list[cmds.CommandEvent] = []

        def finished() -> bool:
            done.extend(
                e
                for e in self.events
                if isinstance(e, cmds.CommandAccepted | cmds.CommandFailed) and e.handle == h
            )
            return bool(done)

        self.run(finished, max_s=5.0)
        return done[0]


@pytest.mark.parametrize("signed", [False, True])
def test_companion_flies_the_mock(signed: bool) -> None:
    h = Harness(signed)
    h.run(lambda: any(isinstance(e, LinkEstablished) for e in h.events))
    assert h.ep.sysid == 3
    # the telemetry requests (SET_MESSAGE_INTERVAL) are all accepted
    h.run(lambda: h.ep.commands.pending_count() == 0, max_s=10.0)
    assert not [e for e in h.events if isinstance(e, cmds.CommandFailed)]
    # ArduPilot's way (the mock is strict): GUIDED, arm, take off with 0 in unused params
    assert isinstance(h.command(ap.guided()), cmds.CommandAccepted)
    assert isinstance(h.command(cmds.arm()), cmds.CommandAccepted)
    assert isinstance(h.command(ap.takeoff(20.0)), cmds.CommandAccepted)
    h.run(lambda: h.vehicle.state().rel_alt_m > 18.0)
    lat, lon = h.vehicle.state().lat_deg, h.vehicle.state().lon_deg
    assert isinstance(h.command(ap.reposition(lat + 0.002, lon, 20.0, -1.0)), cmds.CommandAccepted)
    assert isinstance(h.command(cmds.change_speed(5.0)), cmds.CommandAccepted)
    h.run(lambda: abs(h.vehicle.state().ground_speed_m_s - 5.0) < 0.3, max_s=30.0)
    assert h.vehicle.state().lat_deg > lat
    refused = h.command(cmds.change_speed(500.0))
    assert isinstance(refused, cmds.CommandFailed) and "DENIED" in refused.message
    types = {e.type for e in h.events if isinstance(e, MessageReceived)}
    assert {"HEARTBEAT", "BATTERY_STATUS", "GLOBAL_POSITION_INT", "VFR_HUD"} <= types
    st = h.vehicle.state()
    assert isinstance(h.command(ap.land(st.lat_deg, st.lon_deg)), cmds.CommandAccepted)
    snap = h.ep.snapshot(h.t)
    assert snap.up and snap.lost == 0
    assert h.ep.stats.bad_frames == 0 and h.ep.stats.bad_signature == 0
