"""Live and offline plan the same legs for the same envelope, phases included (issue 17), and a
mock at its defaults bounds the live band where the offline plans go (70-120 km/h)."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.app.core import CompanionCore
from companion.config import SwarmConfig, loads_config
from companion.core.compose import SPEEDS_KMH, MissionState
from companion.core.energy import PAPER_PROFILE, kmh_to_m_s
from companion.core.envelope import phases_within
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.plan_within import composer_within
from companion.core.skyway import default_network
from companion.sim.swarm import InMemorySwarm
from sitl_mock.modes import Autopilot
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml

SCENARIO_1 = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 4
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
"""

SLOW_PHASES = {
    Autopilot.ARDUPILOT: (
        ("WPNAV_SPEED_UP", 250.0),
        ("WPNAV_SPEED_DN", 150.0),
        ("WPNAV_ACCEL", 100.0),
    ),
    Autopilot.PX4: (("MPC_Z_VEL_MAX_UP", 2.5), ("MPC_Z_VEL_MAX_DN", 1.5), ("MPC_ACC_HOR", 2.0)),
}


def _first_plan(
    tmp_path: Path, autopilot: Autopilot, params: tuple[tuple[str, float], ...]
) -> tuple[CompanionCore, SwarmConfig]:
    """The leader once it has planned its first leg, the mock vehicle's ``params`` set first."""
    text = swarm_toml(1, (0.3,), 2, (0.0, 900.0), history_dir=tmp_path / "h", predictor="model")
    cfg = loads_config(text, "test.toml", tmp_path)
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_1)
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0, autopilot=autopilot)
    for name, value in params:
        assert sw.vehicles[1].params.set(name, value), name
    sw.vehicles[1]._apply_rate_params()
    sw.run(400.0, stop=lambda s: bool(s.core(1).plan.legs))
    sw.close()
    return sw.core(1), cfg


@pytest.mark.parametrize("autopilot", [Autopilot.ARDUPILOT, Autopilot.PX4])
def test_live_leader_plans_the_vehicles_phases_as_offline(
    tmp_path: Path, autopilot: Autopilot
) -> None:
    lead, cfg = _first_plan(tmp_path, autopilot, SLOW_PHASES[autopilot])
    env = lead.planned_envelope
    assert env is not None and env.climb_m_s == 2.5 and env.descent_m_s == 1.5
    fp = phases_within(DEFAULT_PHASES, env)
    assert lead.composer.fm.flight == fp  # type: ignore[attr-defined]
    # the offline composer for the same envelope plans the same first leg
    offline = composer_within("heuristic", default_network(), PAPER_PROFILE, env)
    leg = offline.next_leg(MissionState.start(cfg.request), (None,))
    live = lead.plan.legs[0]
    assert live.path == leg.path and live.decision == leg.decision.value
    assert tuple(v for _, v in live.phases) == tuple(p.speed_m_s for p in leg.phases)
    assert live.expected_arrival_s == pytest.approx(leg.expected_arrival_s)


@pytest.mark.parametrize("autopilot", [Autopilot.ARDUPILOT, Autopilot.PX4])
def test_mock_defaults_keep_the_offline_band(tmp_path: Path, autopilot: Autopilot) -> None:
    lead, _ = _first_plan(tmp_path, autopilot, ())
    speeds = lead.composer.fm.speeds_m_s  # type: ignore[attr-defined]
    assert speeds == tuple(kmh_to_m_s(v) for v in SPEEDS_KMH)  # 70..120 km/h, as offline
    assert lead.composer.fm.flight == DEFAULT_PHASES  # type: ignore[attr-defined]
