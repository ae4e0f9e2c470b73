"""The in-memory swarm: whole deliveries and faults in simulated time, no sockets."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.app.pilot import Stage
from companion.config import load_config, loads_config
from companion.sim.swarm import InMemorySwarm, NetConfig
from sitl_mock.scenario import load_scenario, resolve_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3, SCENARIO_KILL, SCENARIO_LINK


def _swarm(tmp: Path, cfg_text: str, scenario_text: str, **kw: object) -> InMemorySwarm:
    sc = tmp / "scenario.toml"
    sc.write_text(scenario_text)
    cfg = loads_config(cfg_text, "test.toml", tmp)
    return InMemorySwarm(cfg, load_scenario(sc), **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> InMemorySwarm:
    """``make demo``'s delivery in memory: the same configuration, scenario and old history."""
    from tools.demo import REPO, seed_history, write_run_config

    run = tmp_path_factory.mktemp("demo")
    sc = resolve_scenario("demo")
    write_run_config(REPO / "companion/configs/demo_swarm.toml", run / "swarm.toml", 0, run, sc)
    seed_history(run / "swarm.toml", run, 4, lambda s: None)  # as make demo
    sw = InMemorySwarm(load_config(run / "swarm.toml"), load_scenario(sc))
    sw.run(1500.0)
    sw.close()
    return sw


def test_demo_delivery_in_memory_has_the_demos_route_decisions_and_time(
    demo: InMemorySwarm,
) -> None:
    plan = demo.core(1).plan
    assert plan.done, demo.lines[-20:]
    assert [leg.path for leg in plan.legs] == [(0, 18, 118), (118, 85)]
    assert [leg.reason.split(":")[0] for leg in plan.legs] == [
        "maintain 105 km/h",
        "slow to 100 km/h",
    ]
    assert "drone 3" in plan.legs[1].reason
    t0 = plan.t0_vehicle_s
    assert t0 is not None
    downs = [demo.core(d).pilot.landed_vehicle_s for d in demo.cfg.drone_ids]
    delivery = max(x for x in downs if x is not None) - t0
    assert 540.0 <= delivery <= 560.0  # make demo: ~T+550 s, on time (window 420-720 s)
    assert all(demo.core(d).legs_done == 2 for d in demo.cfg.drone_ids)


def test_demo_soft_failure_is_confirmed_from_energy(demo: InMemorySwarm) -> None:
    c = demo.core(3).watch.confirmed
    assert c is not None and abs(c.multiplier - 1.8) < 0.1
    assert all(demo.core(d).watch.confirmed is None for d in (1, 2, 4, 5))


def test_demo_online_detection_finds_the_failing_drone_after_its_onset_only(
    demo: InMemorySwarm,
) -> None:
    """Issue 15: drone 3 fails at vehicle 260 s (on the ground); its detector fires in the next
    steady cruise; the four healthy drones raise no alarm in the whole mission."""
    d3 = demo.core(3).detect.detection
    assert d3 is not None and d3.t_s > 260.0
    assert all(demo.core(d).detect.detection is None for d in (1, 2, 4, 5))
    f = demo.core(3).forecast
    assert f is not None and f.ttf_s == 0.0 and f.made_at_vehicle_s >= d3.t_s
    lines = [line for line in demo.lines if "fault detected" in line]
    assert len(lines) == 1 and "drone 3: fault detected" in lines[0]
    assert demo.core(3).report()["detection"]["detection"]["vehicle_s"] == d3.t_s


def test_leader_killed_mid_leg_is_replaced_and_delivery_completes(tmp_path: Path) -> None:
    cfg = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 500.0), history_dir=tmp_path / "h",
                     predictor="model")  # fmt: skip
    sw = _swarm(tmp_path, cfg, SCENARIO_KILL, speedup=25.0, net=NetConfig(loss=0.05, dup=0.05,
                jitter_s=0.01, seed=3))  # fmt: skip
    sw.run(2000.0, stop=lambda s: all(s.core(d).pilot.stage is Stage.CRUISE for d in (1, 2, 3)))
    assert sw.is_leader(1)
    sw.kill(1)
    sw.run(sw.sim_s + 10.0 * 25.0, stop=lambda s: s.is_leader(2))  # fmt: skip
    assert sw.is_leader(2)
    rounds_before = len(sw.core(1).rounds)
    assert rounds_before >= 1  # round 1 at the source, led by drone 1
    legs_before = len(sw.core(2).plan.legs)
    sw.run(sw.sim_s + 5.0 * 25.0)  # 5 s of silence: drone 1 (airborne) is waited for
    assert len(sw.core(2).plan.legs) == legs_before and not sw.core(2).plan.done
    sw.restart(1)
    sw.run(3000.0)
    sw.close()
    plan = sw.core(2).plan
    assert plan.done and plan.leader == 2, sw.lines[-30:]
    assert plan.lost == () and sw.core(2).report()["delivery"] == "complete"
    assert all(sw.core(d).legs_done == len(plan.legs) for d in (1, 2, 3))
    rep1 = sw.core(1).report()
    assert len(rep1["rounds"]) >= rounds_before and rep1["starts"] == 2
    assert any("restored its state" in ln for ln in sw.lines)
    assert any("resuming" in ln for ln in sw.lines)
    c = sw.core(3).watch.confirmed
    assert c is not None and abs(c.multiplier - 1.6) < 0.05


def test_follower_killed_is_lost_and_the_others_deliver_partially(tmp_path: Path) -> None:
    cfg = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 900.0), history_dir=tmp_path / "h",
                     predictor="model")  # fmt: skip
    cfg = cfg.replace("[request]", "peer_lost_s = 20\n[request]")
    sw = _swarm(tmp_path, cfg, SCENARIO_3, speedup=25.0)
    sw.run(2000.0, stop=lambda s: all(s.core(d).pilot.stage is Stage.CRUISE for d in (1, 2, 3)))
    sw.kill(3)
    sw.run(3000.0)
    sw.close()
    plan = sw.core(1).plan
    assert plan.done, sw.lines[-30:]
    assert all(sw.core(d).legs_done == len(plan.legs) for d in (1, 2))
    assert plan.lost == (3,)
    rep = sw.core(1).report()
    assert rep["delivery"] == "partial" and rep["lost"] == [3]
    assert any("drone 3 lost" in ln for ln in sw.lines)
    assert not any("swarm landed at the destination" in ln for ln in sw.lines)


def test_vehicle_link_loss_of_5_s_recovers_and_the_flight_continues(tmp_path: Path) -> None:
    speedup = 5.0
    cfg = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                     predictor="model", sign_key="a1" * 32)  # fmt: skip
    sw = _swarm(tmp_path, cfg, SCENARIO_LINK.format(start=40.0, end=40.0 + 5.0 * speedup),
                speedup=speedup)  # fmt: skip
    stage: list[Stage] = []

    def lost(s: InMemorySwarm) -> bool:
        if s.core(1).counters.link_lost and not stage:
            stage.append(s.core(1).pilot.stage)
        return False

    sw.run(2000.0, stop=lost)
    sw.close()
    c1 = sw.core(1)
    assert stage == [Stage.CRUISE]
    assert c1.counters.link_lost >= 1 and c1.counters.link_recovered == c1.counters.link_lost
    assert c1.plan.done and c1.legs_done == 1, sw.lines[-20:]
    st = c1.link.endpoint.stats if c1.link is not None else None
    assert st is not None and st.bad_signature == 0
