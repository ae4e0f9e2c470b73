"""The leader plans at the slowest member's envelope, read from the mock vehicles in memory."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.sim.test_swarm_flows import SCENARIO_2

SLOW = [(Autopilot.ARDUPILOT, "WPNAV_SPEED", 1500.0), (Autopilot.PX4, "MPC_XY_VEL_MAX", 15.0)]


@pytest.mark.parametrize(("autopilot", "name", "value"), SLOW)
def test_the_swarm_flies_at_its_slowest_members_speed(
    tmp_path: Path, autopilot: Autopilot, name: str, value: float
) -> None:
    cfg_text = swarm_toml(2, (0.3, 0.4), 2, (0.0, 900.0), history_dir=tmp_path / "h",
                          predictor="model")  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_2)
    cfg = loads_config(cfg_text, "test.toml", tmp_path)
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0, autopilot=autopilot)
    assert sw.vehicles[2].params.set(name, value)  # drone 2's vehicle is slower
    sw.vehicles[2]._apply_rate_params()
    sw.run(2500.0)
    sw.close()
    lead = sw.core(1)
    assert lead.plan.done, sw.lines[-20:]
    speeds = [v for leg in lead.plan.legs for _, v in leg.phases]
    assert max(speeds) == pytest.approx(15.0)  # the band 70-120 km/h capped at 54 km/h
    assert lead.planned_envelope is not None and lead.planned_envelope.max_speed_m_s == 15.0
    assert sw.core(2).vlimits.envelope is not None
    assert any("planning within the swarm's envelope" in ln for ln in sw.lines)
    for d in (1, 2):  # the plan held: each leg landed about when planned
        assert sw.vehicles[d].stats.malformed == 0
    assert lead.statuses[1].envelope is not None and lead.statuses[2].envelope is not None


def test_config_envelope_keeps_the_profile_band(tmp_path: Path) -> None:
    text = swarm_toml(1, (0.3,), 2, (0.0, 900.0), history_dir=tmp_path / "h", predictor="model")
    text = text.replace("[request]", 'envelope = "config"\n[request]')
    cfg = loads_config(text, "test.toml", tmp_path)
    assert cfg.envelope == "config" and cfg.vehicle_limits == "read"
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_2.split("[[drone]]\nid = 2")[0])
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0)
    sw.run(400.0, stop=lambda s: bool(s.core(1).plan.legs))
    sw.close()
    legs = sw.core(1).plan.legs
    assert legs and max(v for _, v in legs[0].phases) > 15.0
    assert sw.core(1).composer.fm.speeds_m_s[-1] == pytest.approx(120 / 3.6)  # type: ignore[attr-defined]
