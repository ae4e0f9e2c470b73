"""The companion app flying a live mock swarm on loopback: the same scenario live and through
the offline simulator composes the same route and speed decisions."""

from __future__ import annotations

from pathlib import Path

from companion.core.compose import Degradation, make_composer
from companion.core.energy import PAPER_PROFILE
from companion.core.sim import FailureScenario, ScenarioPredictor, run_mission
from companion.core.skyway import default_network
from tests.companion._app_harness import run_live, swarm_toml

PAYLOADS = (0.3, 0.5, 0.4)
SCENARIO = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 3
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone]]
id = 2
payload_kg = 0.5
[drone.soft_failure]
at_s = 40.0
multiplier = 1.6
[[drone]]
id = 3
payload_kg = 0.4
"""


async def test_live_and_offline_compose_the_same_legs(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO)
    cfg = swarm_toml(
        3, PAYLOADS, 63, (200.0, 400.0), composer="heuristic", predictor="oracle",
        scenario=scenario, history_dir=tmp_path / "history",
    )  # fmt: skip
    run = await run_live(tmp_path, cfg, scenario, speedup=25.0, timeout_s=60.0)
    assert all(code == 0 for code in run.codes.values()), (run.codes, run.lines[-20:])
    plan = run.plan()
    assert plan["done"]
    t0 = plan["t0_vehicle_s"]
    # the same scenario offline: the true failure in mission time, predicted exactly
    true = (None, Degradation(40.0 - t0, 1.6), None)
    net = default_network()
    composer = make_composer("heuristic", net, PAPER_PROFILE)
    offline = run_mission(
        composer, net, PAPER_PROFILE, run.cfg.request,
        ScenarioPredictor(PAPER_PROFILE, FailureScenario(true, true)), true,
    )  # fmt: skip
    assert offline.success
    live_legs = [(tuple(leg["path"]), leg["decision"], tuple(round(v, 9) for _, v in leg["phases"]))
                 for leg in plan["legs"]]  # fmt: skip
    off_legs = [(leg.path, leg.decision.value, tuple(round(p.speed_m_s, 9) for p in leg.phases))
                for leg in offline.legs]  # fmt: skip
    assert live_legs == off_legs
    assert len(live_legs) >= 2  # a stop at a node, so the state handover is exercised
    assert abs(plan["state_time_s"] - (offline.delivery_s or 0.0)) < 1e-6
    # every drone really flew the route and landed at the destination
    for c in run.companions.values():
        assert c.core.legs_done == len(plan["legs"])
    # the truth the mock recorded matches the scenario
    d2 = next(d for d in run.truth["drones"] if d["sysid"] == 2)
    assert d2["soft_failures"][0]["multiplier"] == 1.6
    assert all(d["hard_failure_s"] is None for d in run.truth["drones"])
