"""End to end in memory: federated datagrams captured before a restart, replayed after it."""

from __future__ import annotations

from pathlib import Path

from companion.app.pilot import Stage
from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from companion.store.history import FlightHistory
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3


def test_replay_to_a_restarted_follower_is_refused_and_the_swarm_delivers(tmp_path: Path) -> None:
    text = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 900.0), history_dir=tmp_path / "h",
                      predictor="model")  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_3)
    cfg = loads_config(text, "test.toml", tmp_path)
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=25.0)
    captured: list[bytes] = []
    send = sw.net.send

    def tap(dest: int, data: bytes, mono_s: float) -> None:
        if dest == 3:
            captured.append(data)  # what an attacker on the peer network records
        send(dest, data, mono_s)

    sw.net.send = tap  # type: ignore[method-assign]
    sw.run(2000.0, stop=lambda s: all(s.core(d).pilot.stage is Stage.CRUISE for d in (1, 2, 3)))
    sw.kill(3)
    sw.restart(3)
    node = sw.drones[3].peer.node
    for data in captured:
        node.receive(data, sw.mono_s)
    st = node.wire.stats
    assert st.accepted == 0 and st.stale_epoch == len(captured) > 10
    sw.run(3000.0)
    sw.close()
    assert st.accepted > 0  # the peers moved to a new generation and are heard again
    plan = sw.core(1).plan
    assert plan.done and all(sw.core(d).legs_done == len(plan.legs) for d in (1, 2, 3))
    with FlightHistory.open(tmp_path / "h" / "drone3.sqlite", 3) as h:
        assert h.meta("swarm_id") == str(cfg.swarm_id) and h.meta("fl_replay") is not None
