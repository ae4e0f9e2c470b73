"""Completion waits for every drone; a silent follower is waited for, then lost, then rejoins."""

from __future__ import annotations

from pathlib import Path

from companion.app.pilot import Stage
from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3

SPEEDUP = 25.0


def _swarm(tmp: Path, peer_lost_s: float) -> InMemorySwarm:
    cfg = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 900.0), history_dir=tmp / "h",
                     predictor="model")  # fmt: skip
    cfg = cfg.replace("[request]", f"peer_lost_s = {peer_lost_s}\n[request]")
    sc = tmp / "scenario.toml"
    sc.write_text(SCENARIO_3)
    return InMemorySwarm(loads_config(cfg, "t.toml", tmp), load_scenario(sc), speedup=SPEEDUP)


def _cruising(s: InMemorySwarm) -> bool:
    return all(s.core(d).pilot.stage is Stage.CRUISE for d in (1, 2, 3))


def test_follower_silent_less_than_the_timeout_is_waited_for(tmp_path: Path) -> None:
    sw = _swarm(tmp_path, peer_lost_s=120.0)
    sw.run(2000.0, stop=_cruising)
    sw.kill(3)
    legs = len(sw.core(1).plan.legs)
    # 8 s of silence (past the 4-s staleness, < 120 s): drones 1 and 2 land and wait; drone 3's
    # vehicle flies on to the leg's end and hovers there
    sw.run(sw.sim_s + 8.0 * SPEEDUP, stop=lambda s: s.core(1).legs_done == 1)
    sw.run(sw.sim_s + 8.0 * SPEEDUP)
    assert len(sw.core(1).plan.legs) == legs and not sw.core(1).plan.done
    assert sw.core(1).plan.lost == ()
    sw.restart(3)
    sw.run(4000.0)
    sw.close()
    plan = sw.core(1).plan
    assert plan.done and plan.lost == (), sw.lines[-20:]
    assert all(sw.core(d).legs_done == len(plan.legs) for d in (1, 2, 3))
    assert sw.core(1).report()["delivery"] == "complete"
    assert not any("lost" in ln and "drone 3" in ln for ln in sw.lines)


def test_lost_follower_that_restarts_rejoins(tmp_path: Path) -> None:
    sw = _swarm(tmp_path, peer_lost_s=15.0)
    sw.run(2000.0, stop=_cruising)
    sw.kill(3)
    sw.run(sw.sim_s + 3000.0, stop=lambda s: s.core(1).plan.lost == (3,))
    assert sw.core(1).plan.lost == (3,), sw.lines[-20:]
    sw.restart(3)
    sw.run(sw.sim_s + 200.0, stop=lambda s: s.core(1).plan.lost == ())
    sw.close()
    assert sw.core(1).plan.lost == ()
    assert any("drone 3 rejoined" in ln for ln in sw.lines)
    events = [e["event"] for e in sw.core(1).report()["peers"]]
    assert events == ["lost", "rejoined"]
