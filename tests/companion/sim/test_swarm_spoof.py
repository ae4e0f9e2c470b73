"""A spoofer with drone 3's system id on another address, in the in-memory swarm: the vehicle
stays locked, 20,000 HEARTBEATs are counted and logged once, and drone 3 still delivers (its
commands go to its own vehicle)."""

from __future__ import annotations

from pathlib import Path

from companion.app.pilot import Stage
from companion.config import loads_config
from companion.mavlink.dialect import mavlink2
from companion.sim.swarm import InMemorySwarm, vehicle_source
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3

ATTACKER = ("127.0.0.1", 40112)


def test_spoofed_vehicle_is_dropped_and_drone_3_delivers(tmp_path: Path) -> None:
    cfg_text = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 900.0), history_dir=tmp_path / "h",
                          predictor="model")  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_3)
    sw = InMemorySwarm(loads_config(cfg_text, "test.toml", tmp_path), load_scenario(sc),
                       speedup=25.0)  # fmt: skip
    sw.run(2000.0, stop=lambda s: s.core(3).pilot.stage is Stage.CRUISE)
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
    hb = mav.heartbeat_encode(
        mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4
    )
    sent = 0
    while sent < 20_000:  # 200 per step while drone 3 cruises
        for _ in range(200):
            sw.inject(3, bytes(hb.pack(mav)), ATTACKER)
            mav.seq = (mav.seq + 1) % 256
        sent += 200
        sw.step()
    sw.run(3000.0)
    sw.close()
    ep = sw.drones[3].link.endpoint
    assert ep.stats.spoofed == 20_000
    assert ep.destination == vehicle_source(3)
    plan = sw.core(1).plan
    assert plan.done, sw.lines[-30:]
    assert sw.core(3).legs_done == len(plan.legs)
    firsts = [ln for ln in sw.lines if "from 127.0.0.1:40112 are dropped" in ln]
    assert len(firsts) == 1 and firsts[0].startswith("drone 3: ")


def _key_swarm(tmp_path: Path, ours: str | None, theirs: str | None) -> InMemorySwarm:
    cfg_text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                          predictor="model", sign_key=ours)  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_3.split("[[drone]]\nid = 3")[0])
    return InMemorySwarm(loads_config(cfg_text, "test.toml", tmp_path), load_scenario(sc),
                         speedup=5.0, vehicle_sign_key_hex=theirs)  # fmt: skip


def test_wrong_signing_key_is_one_line_within_5_s(tmp_path: Path) -> None:
    sw = _key_swarm(tmp_path, "a1" * 32, "b2" * 32)
    sw.run(5.0 * sw.speedup)  # 5 s on the companions' monotonic clock
    sw.close()
    for d in (1, 2):
        wrong = [ln for ln in sw.lines if ln.startswith(f"drone {d}: vehicle frames fail the")]
        assert len(wrong) == 1, sw.lines[-10:]
        assert "(wrong key? " in wrong[0] and "frames rejected from 127.0.0.1:1454" in wrong[0]
    assert not any("vehicle link up" in ln for ln in sw.lines)


def test_vehicle_signs_but_no_key_is_one_line(tmp_path: Path) -> None:
    sw = _key_swarm(tmp_path, None, "b2" * 32)
    sw.run(5.0 * sw.speedup)
    sw.close()
    line = "drone 1: the vehicle signs its frames but no sign key is configured (swarm.sign_key)"
    assert sw.lines.count(line) == 1
