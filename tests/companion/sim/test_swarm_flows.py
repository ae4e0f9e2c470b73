"""Whole deliveries in memory with each autopilot flavour of the mock, flown by its flow."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import loads_config
from companion.core.skyway import haversine_m
from companion.sim.swarm import InMemorySwarm
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml

SCENARIO_2 = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 4
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone]]
id = 2
payload_kg = 0.4
"""


@pytest.mark.parametrize(("autopilot", "flow"), [(Autopilot.ARDUPILOT, "ardupilot"),
                                                 (Autopilot.PX4, "px4")])  # fmt: skip
def test_two_drones_deliver_with_the_autopilots_own_flow(
    tmp_path: Path, autopilot: Autopilot, flow: str
) -> None:
    cfg_text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                          predictor="model")  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_2)
    cfg = loads_config(cfg_text, "test.toml", tmp_path)
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0, autopilot=autopilot)
    sw.run(2000.0)
    sw.close()
    plan = sw.core(1).plan
    assert plan.done, sw.lines[-20:]
    pad = sw.core(1).net.node(plan.legs[-1].path[-1])
    for d in (1, 2):
        core = sw.core(d)
        assert core.pilot.flow.name == flow
        assert core.autopilot.capabilities is not None  # AUTOPILOT_VERSION came
        assert core.legs_done == len(plan.legs)
        v = core.view
        assert v.lat_deg is not None and v.lon_deg is not None
        assert haversine_m(v.lat_deg, v.lon_deg, pad.lat_deg, pad.lon_deg) < 30.0
        veh = sw.vehicles[d]
        assert veh.stats.malformed == 0 and veh.stats.unsupported_command == 0
