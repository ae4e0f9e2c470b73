"""The swarm edge without sockets: clock, placement, tlog format, CLI parsers."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from companion.core.skyway import default_network, haversine_m
from sitl_mock.cli import CliError, parse_gcs, parse_key
from sitl_mock.scenario import ScenarioError, load_scenario, loads_scenario
from sitl_mock.server import SimClock, Swarm, SwarmConfig, TlogWriter


def test_sim_clock_runs_at_the_speedup() -> None:
    wall = [100.0]
    clock = SimClock(20.0, wall=lambda: wall[0])
    wall[0] += 1.5
    assert clock.now() == pytest.approx(30.0)
    assert clock.wall_delay(40.0) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        SimClock(0.0)


def test_swarm_places_drones_from_the_scenario() -> None:
    net = default_network()
    swarm = Swarm(SwarmConfig(count=5, network=net, scenario=load_scenario("showcase")), 1.7e9)
    node = net.node(0)
    homes = [(v.home_lat_deg, v.home_lon_deg) for v in swarm.vehicles]
    assert len(set(homes)) == 5
    assert all(haversine_m(lat, lon, node.lat_deg, node.lon_deg) < 5.0 for lat, lon in homes)
    assert [v.payload_kg for v in swarm.vehicles] == [0.5, 1.0, 0.8, 0.3, 1.5]
    assert swarm.vehicles[4].battery.remaining_pct == pytest.approx(90.0)
    assert [d["sysid"] for d in swarm.truth.to_dict()["drones"]] == [1, 2, 3, 4, 5]


def test_swarm_rejects_unknown_start_node() -> None:
    scenario = loads_scenario("[swarm]\nstart_node = 5000\n", "s.toml")
    with pytest.raises(ScenarioError, match=r"^s\.toml:2: start_node 5000"):
        Swarm(SwarmConfig(count=1, network=default_network(), scenario=scenario))


def test_tlog_records_are_timestamp_then_frame(tmp_path: Path) -> None:
    w = TlogWriter(tmp_path / "x.tlog")
    w.write(1_700_000_000_000_000, b"\xfd\x01")
    w.close()
    data = (tmp_path / "x.tlog").read_bytes()
    assert struct.unpack(">Q", data[:8])[0] == 1_700_000_000_000_000 and data[8:] == b"\xfd\x01"


def test_cli_parsers() -> None:
    assert parse_gcs("udpout:10.0.0.2:14550") == ("10.0.0.2", 14550)
    assert parse_gcs("none") is None
    for bad in ("udpin:1.2.3.4:5", "udpout:host", "udpout:h:99999"):
        with pytest.raises(CliError):
            parse_gcs(bad)
    assert parse_key("ab" * 32) == bytes([0xAB] * 32)
    with pytest.raises(CliError):
        parse_key("zz" * 32)
