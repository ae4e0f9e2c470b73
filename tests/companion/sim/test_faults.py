"""ChaosSwarm: injected datagrams are counted and dropped, vehicles reboot or are replaced."""

from __future__ import annotations

from pathlib import Path

from companion.config import loads_config
from companion.sim.faults import ChaosSwarm
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml
from tests.companion.test_app_reliability import SCENARIO_3


def _swarm(tmp: Path, sign_key: str | None = None) -> ChaosSwarm:
    sc = tmp / "scenario.toml"
    sc.write_text(SCENARIO_3)
    text = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 900.0), history_dir=tmp / "h",
                      predictor="model", sign_key=sign_key)  # fmt: skip
    return ChaosSwarm(loads_config(text, "test.toml", tmp), load_scenario(sc), speedup=25.0)


def _until_linked(sw: ChaosSwarm) -> None:
    sw.run(200.0, stop=lambda s: all(s.core(d).counters.telemetry > 5 for d in s.drones))


def test_garbage_into_peers_and_vehicle_links_is_counted_and_dropped(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    _until_linked(sw)
    for _ in range(50):
        sw.inject_peer(1, b"\x00garbage")
        sw.inject_vehicle(1, b"\xfd\x09garbage")
    sw.run(sw.sim_s + 5.0)
    ws = sw.drones[1].peer.node.wire.stats
    assert ws.datagrams_in - ws.accepted >= 50
    assert sw.injected_peer == 50 and sw.injected_vehicle == 50
    assert sw.core(1).counters.telemetry > 5
    sw.close()


def test_the_tap_keeps_recent_peer_datagrams_for_replays(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    _until_linked(sw)
    sw.run(sw.sim_s + 30.0)
    assert sw.tap.recent
    dest, data = sw.tap.recent[-1]
    before = sw.drones[dest].peer.node.wire.stats.replayed
    sw.inject_peer(dest, data)
    sw.inject_peer(dest, data)
    assert sw.drones[dest].peer.node.wire.stats.replayed >= before + 1
    sw.close()


def test_fresh_vehicle_boots_from_zero_at_its_start_node(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    _until_linked(sw)
    old = sw.vehicles[2]
    new = sw.fresh_vehicle(2)
    assert sw.vehicles[2] is new and new is not old
    assert new.booted_at_s == sw.sim_s and new.config is old.config
    sw.reboot_vehicle(1)
    assert sw.vehicles[1].reboots == 1
    sw.close()


def test_stop_and_resume_keep_the_core(tmp_path: Path) -> None:
    sw = _swarm(tmp_path)
    _until_linked(sw)
    core = sw.core(3)
    sw.stop(3)
    n = core.counters.telemetry
    sw.run(sw.sim_s + 10.0)
    assert core.counters.telemetry == n
    sw.resume(3)
    sw.run(sw.sim_s + 10.0)
    assert sw.core(3) is core and core.counters.telemetry > n
    sw.close()


def test_a_companion_with_the_wrong_key_rejects_the_vehicles_frames(tmp_path: Path) -> None:
    sw = _swarm(tmp_path, sign_key="11" * 32)
    sw.set_link_key(1, "22" * 32)
    sw.run(60.0)
    assert sw.drones[1].link.endpoint.stats.bad_signature > 0
    assert sw.core(1).counters.telemetry == 0
    sw.close()
