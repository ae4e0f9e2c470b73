"""Readiness and vehicle reboots in the in-memory swarm: the swarm departs together once every
vehicle is ready; a drone that never gets ready stops the mission with its reason; a vehicle
that reboots mid-leg is detected and the leg resumed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from companion.app.pilot import Stage
from companion.config import loads_config
from companion.mavlink.dialect import mavlink2 as M
from companion.sim.swarm import InMemorySwarm
from sitl_mock import telemetry
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml

SCENARIO_2 = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 5
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone]]
id = 2
payload_kg = 0.4
"""
SPEEDUP = 10.0


def _swarm(tmp: Path, ready_timeout_s: float = 120.0) -> InMemorySwarm:
    sc = tmp / "scenario.toml"
    sc.write_text(SCENARIO_2)
    text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp / "h", predictor="model")
    text = text.replace(
        "telemetry_hz = 1", f"telemetry_hz = 1\nready_timeout_s = {ready_timeout_s}"
    )
    return InMemorySwarm(loads_config(text, "test.toml", tmp), load_scenario(sc), speedup=SPEEDUP)


def no_fix_until(monkeypatch: pytest.MonkeyPatch, sysid: int, until_s: float) -> None:
    """Vehicle ``sysid`` reports no GPS fix (and ArduPilot's pre-arm text) until ``until_s``."""
    real = telemetry.PRODUCERS[M.MAVLINK_MSG_ID_GPS_RAW_INT]

    def gps(v: Any) -> None:
        if v.sysid != sysid or v.now_s >= until_s:
            real(v)
            return
        v._emit(M.MAVLink_gps_raw_int_message(v._unix_us(), 1, 0, 0, 0, 9999, 9999, 0, 0, 0))
        if int(v.now_s * 2) % 10 == 0:  # every 5 s, as ArduPilot repeats its pre-arm failure
            v._status_text(M.MAV_SEVERITY_CRITICAL, "PreArm: Need 3D Fix")

    monkeypatch.setitem(telemetry.PRODUCERS, M.MAVLINK_MSG_ID_GPS_RAW_INT, gps)


def test_the_swarm_departs_together_once_the_late_vehicle_has_its_fix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    no_fix_until(monkeypatch, 2, 80.0)
    sw = _swarm(tmp_path)
    sw.run(2000.0)
    sw.close()
    c1, c2 = sw.core(1), sw.core(2)
    assert c1.plan.done and c1.stopped is None, sw.lines[-20:]
    t0 = c1.plan.t0_vehicle_s
    assert t0 is not None and t0 >= 80.0  # not before drone 2's fix
    shown = [ln for ln in sw.lines if ln.startswith("drone 2: vehicle not ready")]
    assert shown and "GPS: no 3D fix (fix 1, 0 sats)" in shown[0]
    assert any("autopilot: PreArm: Need 3D Fix" in ln for ln in shown)
    assert len(shown) <= 4  # shown when the reason changes, not every tick
    assert any(ln.startswith("drone 2: vehicle ready (departure)") for ln in sw.lines)
    rep = c2.report()["readiness"]
    assert rep["waits_s"][0]["why"] == "departure" and rep["stopped"] is None
    # the strict mock's own pre-arm period (sensors, EKF) comes first, then drone 2's late fix
    assert "GPS: no 3D fix" in rep["reasons"][0]["reason"]
    assert rep["reasons"][-2]["reason"].startswith("GPS: no 3D fix")
    assert all(sw.core(d).legs_done == 1 for d in (1, 2))


def test_a_vehicle_never_ready_stops_the_mission_with_its_reason(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    no_fix_until(monkeypatch, 2, 1e9)
    sw = _swarm(tmp_path, ready_timeout_s=5.0)
    sw.run(400.0)  # bounded: 40 s of companion time
    sw.close()
    c1, c2 = sw.core(1), sw.core(2)
    assert c2.stopped is not None and c2.stopped.startswith("drone 2 not ready after 5 s: GPS: no")
    assert "autopilot: PreArm: Need 3D Fix" in c2.stopped
    assert c1.plan.done and not c1.plan.legs  # the leader aborted before any leg
    assert c1.plan.extra["abort"] == c2.stopped and c1.stopped == c2.stopped
    assert c1.report()["abort"] == c2.stopped
    assert all(sw.core(d).finished(sw.mono_s) for d in (1, 2))  # both stopped cleanly
    assert any("(leader): mission aborted: drone 2 not ready" in ln for ln in sw.lines)


def _reboot(v: Any) -> None:
    """Only the autopilot's boot clock restarts, the flight goes on: ArduPilot's in-flight
    watchdog-reset recovery (a full :meth:`Vehicle.reboot` in the air is a crash)."""
    v.booted_at_s = v.now_s


def test_a_vehicle_reboot_mid_leg_is_detected_and_the_leg_resumed(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    sw.run(2000.0, stop=lambda s: s.core(2).pilot.stage is Stage.CRUISE)
    before = sw.core(2).view.vehicle_s
    assert before is not None
    _reboot(sw.vehicles[2])
    sw.run(2000.0)
    sw.close()
    c1, c2 = sw.core(1), sw.core(2)
    assert c1.plan.done and c1.stopped is None, sw.lines[-20:]
    assert c2.legs_done == 1
    changes = c2.report()["readiness"]["vehicle_changes"]
    assert [c["kind"] for c in changes] == ["rebooted"] and changes[0]["busy"]
    assert changes[0]["vehicle_s"] >= before  # the vehicle clock never went back
    assert any(ln.startswith("drone 2: vehicle rebooted") for ln in sw.lines)
    assert any("resuming leg 1 after the change" in ln for ln in sw.lines)
    assert c2.view.vehicle_s is not None and c2.view.vehicle_s > before


def test_a_mock_reboot_on_the_pad_before_departure_is_waited_out(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    sw.run(2000.0, stop=lambda s: s.core(2).vwatch.last.ready)
    sw.vehicles[2].reboot(sw.sim_s)
    sw.run(3000.0)
    sw.close()
    c1, c2 = sw.core(1), sw.core(2)
    assert c1.plan.done and c1.stopped is None, sw.lines[-20:]
    assert [c["kind"] for c in c2.report()["readiness"]["vehicle_changes"]] == ["rebooted"]
    assert all(sw.core(d).legs_done == 1 for d in (1, 2))
