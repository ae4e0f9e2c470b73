"""A swarm-wide vehicle restart mid-leg (``sitl-mock`` killed and started again): the mission
clock counts the outage, the leader re-composes from the fresh vehicles' node and the swarm
arrives inside the window, not before it opens."""

from __future__ import annotations

from pathlib import Path

from companion.app.pilot import Stage
from companion.config import loads_config
from companion.sim.faults import ChaosSwarm
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3

SPEEDUP = 25.0
WINDOW = (600.0, 900.0)  # opens well after a fault-free arrival (~T+345 s): the swarm must wait


def test_swarm_wide_vehicle_restart_mid_leg_arrives_inside_the_window(tmp_path: Path) -> None:
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_3)
    text = swarm_toml(3, (0.3, 0.5, 0.4), 63, WINDOW, history_dir=tmp_path / "h",
                      predictor="model", cruise_alt_m=30.0)  # fmt: skip
    sw = ChaosSwarm(loads_config(text, "t.toml", tmp_path), load_scenario(sc), speedup=SPEEDUP)
    sw.run(2000.0, stop=lambda s: all(s.core(d).pilot.stage is Stage.CRUISE for d in (1, 2, 3)))
    sw.run(sw.sim_s + 20.0)  # mid-leg 1 (0-18)
    t0 = sw.core(1).plan.t0_vehicle_s
    assert t0 is not None and len(sw.core(1).plan.legs) == 1
    gap = 5.0 * SPEEDUP  # 5 companion s of silence
    for d in sw.drones:
        sw.vehicle_outage(d, sw.sim_s, sw.sim_s + gap + sw.step_s)
    sw.run(sw.sim_s + gap)
    for d in sw.drones:
        sw.fresh_vehicle(d)
    dest = sw.cfg.request.destination_node
    arrived: dict[int, float] = {}
    while sw.sim_s < 2500.0:
        sw.step()
        for d in sw.drones:
            if d not in arrived and sw.mock.world.node_of(d) == dest:
                arrived[d] = sw.sim_s - t0  # the vehicle clock of boot 1 = simulated time
        if all(x.core.finished(sw.mono_s) for x in sw.drones.values()):
            break
    sw.close()
    plan = sw.core(1).plan
    assert plan.done and sorted(arrived) == [1, 2, 3], sw.lines[-20:]
    assert all(WINDOW[0] <= t <= WINDOW[1] for t in arrived.values()), arrived
    # the outage is counted: each companion's vehicle clock is the simulated time
    for d in sw.drones:
        v = sw.core(d).view.vehicle_s
        assert v is not None and abs(v - sw.sim_s) < 2.0
    # re-composed from node 0 (where the fresh vehicles stand), after the restart
    assert any("re-composed from node 0" in ln for ln in sw.lines), sw.lines
    assert plan.legs[1].path[0] == 0 and plan.legs[-1].path[-1] == dest
    assert plan.legs[-1].takeoff_s is not None
