"""Skyway networks: loaders, builder, file format, errors."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import pytest

from companion.core.skyway import (
    BuildParams,
    NetworkFileError,
    NoPathError,
    UnknownNodeError,
    build_skyway,
    default_network,
    dumps_network,
    haversine_m,
    load_karduni,
    load_manhattan,
    load_network,
    loads_network,
    utm_to_latlon,
)
from companion.paths import data_dir

SKYWAY = data_dir() / "skyway"
needs_data = pytest.mark.skipif(not SKYWAY.is_dir(), reason="../shared/data not present")


def test_default_network_shape() -> None:
    net = default_network()
    assert len(net.nodes) == 208
    assert nx.is_connected(net.graph)
    assert all(1 <= n.pads <= 5 for n in net.nodes)
    lengths = [s[2] for s in net.segments]
    assert min(lengths) >= 1000.0 and max(lengths) <= 3600.0
    assert net.provenance["tool"].startswith("python -m tools.skyway build")


def test_segment_lengths_are_great_circle() -> None:
    net = default_network()
    a, b, length = net.segments[0]
    assert length == pytest.approx(net.straight_line_m(a, b), abs=0.1)


def test_round_trip_is_byte_identical() -> None:
    net = default_network()
    text = dumps_network(net)
    assert dumps_network(loads_network(text)) == text


@needs_data
def test_rebuild_matches_committed_default() -> None:
    street = load_manhattan(SKYWAY / "nyc_manhattan")
    rebuilt = build_skyway(street, BuildParams())
    committed = default_network()
    assert rebuilt.nodes == committed.nodes
    assert rebuilt.segments == committed.segments


@needs_data
def test_manhattan_loader() -> None:
    g = load_manhattan(SKYWAY / "nyc_manhattan")
    assert g.number_of_nodes() == 4091
    u, v, d = next(iter(g.edges(data=True)))
    nu, nv = g.nodes[u], g.nodes[v]
    assert d["length_m"] == pytest.approx(
        haversine_m(nu["lat_deg"], nu["lon_deg"], nv["lat_deg"], nv["lon_deg"])
    )


@needs_data
def test_karduni_loader_and_build() -> None:
    g = load_karduni(SKYWAY / "karduni" / "Surat_Edgelist.csv", utm_zone=43)
    assert g.number_of_nodes() > 2000
    lat, lon = g.nodes["1"]["lat_deg"], g.nodes["1"]["lon_deg"]
    assert 20.0 < lat < 22.5 and 72.0 < lon < 73.5  # Surat, Gujarat
    net = build_skyway(g, BuildParams(n_nodes=40, seed=1))
    assert nx.is_connected(net.graph)


def test_utm_inverse_known_point() -> None:
    # 40.7128 N, 74.0060 W is E 583959.4, N 4507351.0 in zone 18N
    lat, lon = utm_to_latlon(583959.4, 4507351.0, 18)
    assert lat == pytest.approx(40.7128, abs=2e-5) and lon == pytest.approx(-74.0060, abs=2e-5)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(NetworkFileError, match="not found"):
        load_network(tmp_path / "nope.json")


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("{not json", "not JSON"),
        ('{"format": "other"}', "not a skyway-network"),
        ('{"format": "skyway-network/1", "nodes": [{"id": 1}], "segments": []}', "malformed"),
        (
            '{"format": "skyway-network/1", "nodes": [{"id": 0, "lat_deg": 1, "lon_deg": 2,'
            ' "pads": 1}], "segments": [[0, 9, 10.0]]}',
            "unknown node",
        ),
        (
            '{"format": "skyway-network/1", "nodes": [{"id": 0, "lat_deg": 1, "lon_deg": 2,'
            ' "pads": 0}], "segments": []}',
            "pads",
        ),
    ],
)
def test_malformed_network_files(tmp_path: Path, text: str, problem: str) -> None:
    f = tmp_path / "net.json"
    f.write_text(text)
    with pytest.raises(NetworkFileError, match=problem):
        load_network(f)


def test_malformed_street_files(tmp_path: Path) -> None:
    (tmp_path / "points.csv").write_text("1,40.7,-74.0\n2,abc,-74.0\n")
    (tmp_path / "edges.csv").write_text("1,1,2\n")
    with pytest.raises(NetworkFileError, match=r"points\.csv:2"):
        load_manhattan(tmp_path)
    bad = tmp_path / "k.csv"
    bad.write_text("XCoord,START_NODE\n1,2\n")
    with pytest.raises(NetworkFileError, match="missing column"):
        load_karduni(bad, 43)


def test_unknown_node_and_no_path() -> None:
    net = default_network()
    with pytest.raises(UnknownNodeError):
        net.node(9999)
    with pytest.raises(NoPathError):
        net.segment_length_m(0, 0)
