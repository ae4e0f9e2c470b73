"""``[swarm] risk_q`` live: a mock swarm on loopback planned on the 0.1-quantile of the shipped
intervals composes the same legs as the offline simulator with the same ``RiskComposer``."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.core.compose import Degradation, make_composer, with_risk
from companion.core.energy import PAPER_PROFILE
from companion.core.sim import FailureScenario, ScenarioPredictor, run_mission
from companion.core.skyway import default_network
from companion.predict.intervals import load_intervals
from tests.companion._app_harness import run_live, swarm_toml
from tests.companion.test_app_live import PAYLOADS, SCENARIO

pytestmark = pytest.mark.slow
RISK_Q = 0.1


async def test_live_and_offline_compose_the_same_legs_at_risk_q(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO)
    cfg = swarm_toml(
        3, PAYLOADS, 63, (200.0, 400.0), composer="heuristic", predictor="oracle",
        scenario=scenario, history_dir=tmp_path / "history",
    ).replace("[swarm]\n", f"[swarm]\nrisk_q = {RISK_Q}\n", 1)  # fmt: skip
    run = await run_live(tmp_path, cfg, scenario, speedup=25.0, timeout_s=60.0)
    assert all(code == 0 for code in run.codes.values()), (run.codes, run.lines[-20:])
    assert run.cfg.risk_q == RISK_Q
    plan = run.plan()
    assert plan["done"]
    t0 = plan["t0_vehicle_s"]
    true = (None, Degradation(40.0 - t0, 1.6), None)
    net = default_network()
    composer = with_risk(make_composer("heuristic", net, PAPER_PROFILE), RISK_Q, load_intervals())
    offline = run_mission(
        composer, net, PAPER_PROFILE, run.cfg.request,
        ScenarioPredictor(PAPER_PROFILE, FailureScenario(true, true)), true,
    )  # fmt: skip
    live_legs = [(tuple(leg["path"]), leg["decision"], tuple(round(v, 9) for _, v in leg["phases"]))
                 for leg in plan["legs"]]  # fmt: skip
    off_legs = [(leg.path, leg.decision.value, tuple(round(p.speed_m_s, 9) for p in leg.phases))
                for leg in offline.legs]  # fmt: skip
    assert live_legs == off_legs
    assert abs(plan["state_time_s"] - (offline.delivery_s or 0.0)) < 1e-6
    assert any("0.1-quantile" in line for line in run.lines)
