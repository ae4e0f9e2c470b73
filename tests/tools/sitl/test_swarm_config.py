"""The swarm configuration written for N real-SITL companions."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from companion.config import loads_config
from tools.sitl.layout import Home, plan_instances
from tools.sitl.swarm_config import DEMO_SWARM, LegRequest, dumps_toml, swarm_config_toml

REQ = LegRequest(0, 18, 0.0, 900.0)


def _write(tmp_path: Path, n: int) -> str:
    inst = plan_instances(n, Home(40.746922, -73.97122), tmp_path)
    ports = [31000 + i for i in range(n)]
    return swarm_config_toml(DEMO_SWARM.read_text(), inst, ports, tmp_path / "history", REQ)


def test_three_drones_fly_their_own_instance_over_tcp(tmp_path: Path) -> None:
    cfg = loads_config(_write(tmp_path, 3), "sitl.toml")
    assert [d.drone_id for d in cfg.drones] == [1, 2, 3]
    assert [d.vehicle for d in cfg.drones] == [
        "tcp:127.0.0.1:5760",
        "tcp:127.0.0.1:5770",
        "tcp:127.0.0.1:5780",
    ]
    assert [d.peer for d in cfg.drones] == [("127.0.0.1", 31000 + i) for i in range(3)]


def test_no_mock_things_and_the_history_in_the_run_folder(tmp_path: Path) -> None:
    cfg = loads_config(_write(tmp_path, 1), "sitl.toml")
    assert cfg.scenario is None and cfg.gcs is None
    assert cfg.predictor == "model"
    assert cfg.history_dir == tmp_path / "history"


def test_the_request_is_one_leg_with_its_window(tmp_path: Path) -> None:
    cfg = loads_config(_write(tmp_path, 2), "sitl.toml")
    assert (cfg.request.source_node, cfg.request.destination_node) == (0, 18)
    assert (cfg.request.window.start_s, cfg.request.window.end_s) == (0.0, 900.0)
    assert len(cfg.request.packages_kg) == 2


def test_the_demo_swarm_settings_are_kept(tmp_path: Path) -> None:
    demo = tomllib.loads(DEMO_SWARM.read_text())
    cfg = loads_config(_write(tmp_path, 3), "sitl.toml")
    assert cfg.key == bytes.fromhex(demo["swarm"]["key"])
    assert cfg.cruise_alt_m == demo["swarm"]["cruise_alt_m"]
    assert cfg.composer == demo["swarm"]["composer"]
    assert [d.payload_kg for d in cfg.drones] == [d["payload_kg"] for d in demo["drone"][:3]]


def test_peer_ports_must_match_the_instances(tmp_path: Path) -> None:
    inst = plan_instances(2, Home(40.0, -73.0), tmp_path)
    with pytest.raises(ValueError, match="2 instances but 1 peer ports"):
        swarm_config_toml(DEMO_SWARM.read_text(), inst, [31000], tmp_path, REQ)


def test_a_request_the_companions_would_refuse_is_refused_here(tmp_path: Path) -> None:
    inst = plan_instances(1, Home(40.0, -73.0), tmp_path)
    with pytest.raises(ValueError, match=r"request\.destination"):
        swarm_config_toml(
            DEMO_SWARM.read_text(), inst, [31000], tmp_path, LegRequest(0, 0, 0.0, 900.0)
        )


def test_toml_strings_are_escaped_and_non_finite_numbers_refused() -> None:
    text = dumps_toml({"s": {"p": 'C:\\dir "x"', "n": 1.5, "b": True}}, {})
    assert tomllib.loads(text) == {"s": {"p": 'C:\\dir "x"', "n": 1.5, "b": True}}
    with pytest.raises(ValueError, match="finite"):
        dumps_toml({"s": {"x": float("nan")}}, {})


def test_tapped_vehicles_replace_the_instances_links(tmp_path: Path) -> None:
    inst = plan_instances(2, Home(40.0, -73.0), tmp_path)
    links = ["tcp:127.0.0.1:40001", "tcp:127.0.0.1:40002"]
    text = swarm_config_toml(DEMO_SWARM.read_text(), inst, [31000, 31001], tmp_path, REQ, links)
    assert [d.vehicle for d in loads_config(text, "x").drones] == links
    with pytest.raises(ValueError, match="2 instances but 1 vehicle links"):
        swarm_config_toml(DEMO_SWARM.read_text(), inst, [31000, 31001], tmp_path, REQ, links[:1])


def test_each_flight_of_a_series_is_a_new_request_id(tmp_path: Path) -> None:
    inst = plan_instances(1, Home(40.746922, -73.97122), tmp_path)
    text = swarm_config_toml(DEMO_SWARM.read_text(), inst, [31000], tmp_path / "history",
                             LegRequest(0, 18, 0.0, 900.0, request_id=2))  # fmt: skip
    assert loads_config(text, "sitl.toml").request.request_id == 2
    assert loads_config(_write(tmp_path, 1), "sitl.toml").request.request_id == 1
