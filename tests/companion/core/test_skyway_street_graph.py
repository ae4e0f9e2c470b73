"""Street graphs a user brings: OpenStreetMap (.osm, .osm.bz2, .osm.pbf) and node/edge CSVs.

The OSM files are written here (XML by hand, PBF with ``osmium.SimpleWriter``): nothing is
downloaded.
"""

from __future__ import annotations

import bz2
from pathlib import Path

import networkx as nx
import osmium
import pytest
from osmium.osm import mutable

from companion.core.skyway import NetworkFileError, haversine_m, offset_deg
from companion.core.street_graph import load_csv_street_graph, load_osm, load_street_graph

LAT0, LON0 = 60.16, 24.93
Ways = list[tuple[int, list[int], dict[str, str]]]


def _grid(n: int = 4, block_m: float = 200.0) -> tuple[dict[int, tuple[float, float]], Ways]:
    """An n x n street grid (nodes id 1..n*n) as rows and columns of OSM ways, plus extras."""
    nodes = {
        1 + i * n + j: offset_deg(LAT0, LON0, i * block_m, j * block_m)
        for i in range(n)
        for j in range(n)
    }
    ways: Ways = []
    for i in range(n):
        ways.append((100 + i, [1 + i * n + j for j in range(n)], {"highway": "residential"}))
        ways.append((200 + i, [1 + j * n + i for j in range(n)], {"highway": "primary"}))
    # a footpath and a parking aisle across the grid: not drivable
    ways.append((300, [1, 1 + n + 1], {"highway": "footway"}))
    ways.append((301, [2, 2 + n + 1], {"highway": "service", "service": "parking_aisle"}))
    return nodes, ways


def _xml(nodes: dict[int, tuple[float, float]], ways: Ways) -> str:
    out = ["<?xml version='1.0' encoding='UTF-8'?>", '<osm version="0.6" generator="test">']
    out += [
        f'  <node id="{i}" lat="{la:.7f}" lon="{lo:.7f}" version="1"/>'
        for i, (la, lo) in nodes.items()
    ]
    for wid, refs, tags in ways:
        out.append(f'  <way id="{wid}" version="1">')
        out += [f'    <nd ref="{r}"/>' for r in refs]
        out += [f'    <tag k="{k}" v="{v}"/>' for k, v in tags.items()]
        out.append("  </way>")
    out.append("</osm>")
    return "\n".join(out) + "\n"


def _write_all(tmp_path: Path) -> list[Path]:
    nodes, ways = _grid()
    xml = _xml(nodes, ways)
    osm = tmp_path / "city.osm"
    osm.write_text(xml)
    bz = tmp_path / "city.osm.bz2"
    bz.write_bytes(bz2.compress(xml.encode()))
    pbf = tmp_path / "city.osm.pbf"
    w = osmium.SimpleWriter(str(pbf))
    for i, (la, lo) in nodes.items():
        w.add_node(mutable.Node(id=i, location=(lo, la), version=1))
    for wid, refs, tags in ways:
        w.add_way(mutable.Way(id=wid, nodes=refs, tags=tags, version=1))
    w.close()
    return [osm, bz, pbf]


def test_osm_xml_bz2_and_pbf_give_the_same_intersection_graph(tmp_path: Path) -> None:
    graphs = [load_street_graph(p) for p in _write_all(tmp_path)]
    g = graphs[0]
    # every grid node is an intersection or a way end; blocks are edges; no footway/parking
    assert g.number_of_nodes() == 16 and g.number_of_edges() == 24
    assert not g.has_edge("1", "6") and not g.has_edge("2", "7")
    a, b = g.nodes["1"], g.nodes["2"]
    assert g.edges["1", "2"]["length_m"] == pytest.approx(
        haversine_m(a["lat_deg"], a["lon_deg"], b["lat_deg"], b["lon_deg"])
    )
    for other in graphs[1:]:
        assert sorted(other.nodes) == sorted(g.nodes)
        assert sorted(map(sorted, other.edges)) == sorted(map(sorted, g.edges))


def test_osm_way_between_intersections_is_one_edge_with_its_whole_length(tmp_path: Path) -> None:
    # a street bending through two shape points between intersections 1 and 4
    nodes = {i: offset_deg(LAT0, LON0, 0.0, 100.0 * i) for i in range(1, 5)}
    nodes[9] = offset_deg(LAT0, LON0, 100.0, 100.0)
    ways = [(1, [1, 2, 3, 4], {"highway": "tertiary"}), (2, [9, 1], {"highway": "residential"})]
    f = tmp_path / "bend.osm"
    f.write_text(_xml(nodes, ways))
    g = load_osm(f)
    assert sorted(g.nodes) == ["1", "4", "9"]
    assert g.edges["1", "4"]["length_m"] == pytest.approx(300.0, rel=1e-3)


def test_osm_errors_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.osm"
    bad.write_text("<osm><node id=")
    with pytest.raises(NetworkFileError) as err:
        load_osm(bad)
    assert str(bad) in str(err.value) and "\n" not in str(err.value)
    paths = tmp_path / "paths.osm"
    nodes = {1: (LAT0, LON0), 2: offset_deg(LAT0, LON0, 100.0, 0.0)}
    paths.write_text(_xml(nodes, [(1, [1, 2], {"highway": "footway"})]))
    with pytest.raises(NetworkFileError, match="no drivable highway"):
        load_osm(paths)
    with pytest.raises(NetworkFileError, match="not found"):
        load_osm(tmp_path / "none.osm.pbf")


def test_csv_with_and_without_header_and_lengths(tmp_path: Path) -> None:
    n1, n2 = tmp_path / "n1.csv", tmp_path / "n2.csv"
    n1.write_text("id,lat,lon\na,60.17,24.94\nb,60.18,24.94\nc,60.18,24.96\n")
    n2.write_text("a,60.17,24.94\nb,60.18,24.94\nc,60.18,24.96\n")
    e1, e2 = tmp_path / "e1.csv", tmp_path / "e2.csv"
    e1.write_text("from,to,length_m\na,b,1200\nb,a,1150\nb,c,\n")
    e2.write_text("a,b\nb,c\nc,c\n")
    g1, g2 = load_csv_street_graph(n1, e1), load_csv_street_graph(n2, e2)
    assert g1.edges["a", "b"]["length_m"] == 1150.0  # both directions: the shorter
    assert g2.edges["a", "b"]["length_m"] == pytest.approx(1112.0, abs=1.0)
    assert g1.edges["b", "c"]["length_m"] == pytest.approx(g2.edges["b", "c"]["length_m"])
    assert nx.number_of_selfloops(g2) == 0


@pytest.mark.parametrize(
    ("nodes", "edges", "problem"),
    [
        ("a,60.17,24.94\nb,95,24.94\n", "a,b\n", r"n\.csv:2: coordinates out of range"),
        ("a,60.17,24.94\na,60.18,24.94\n", "a,b\n", r"n\.csv:2: duplicate node id"),
        ("a,60.17,24.94\nb,x,24.94\n", "a,b\n", r"n\.csv:2: expected id,lat,lon"),
        ("a,60.17,24.94\nb,60.18,24.94\n", "a,z\n", r"e\.csv:1: unknown node id 'z'"),
        ("a,60.17,24.94\nb,60.18,24.94\n", "a,b,-3\n", r"e\.csv:1: length must be > 0"),
        ("a,60.17,24.94\nb,60.18,24.94\n", "a,b,far\n", r"e\.csv:1: bad length"),
        ("a,60.17,24.94\nb,60.18,24.94\n", "a\n", r"e\.csv:1: expected from,to"),
    ],
)
def test_csv_errors_name_file_and_line(
    tmp_path: Path, nodes: str, edges: str, problem: str
) -> None:
    (tmp_path / "n.csv").write_text(nodes)
    (tmp_path / "e.csv").write_text(edges)
    with pytest.raises(NetworkFileError, match=problem):
        load_csv_street_graph(tmp_path / "n.csv", tmp_path / "e.csv")


def test_csv_needs_an_edges_file(tmp_path: Path) -> None:
    with pytest.raises(NetworkFileError, match="needs its edges CSV"):
        load_street_graph(tmp_path / "n.csv")
