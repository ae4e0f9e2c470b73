"""Skyway networks: rooftop charging nodes joined by straight-line flight segments.

A skyway network is built from a real street network (road intersections stand in for the
buildings whose rooftops carry charging pads), stored as a small deterministic JSON file, and
loaded as an immutable :class:`SkywayNetwork` with a cached ``networkx.Graph`` view. Every file
is validated when loaded (:func:`validate_network`). Your own rooftops and segments:
:func:`make_network`; your own city's streets: :mod:`companion.core.street_graph` then
:func:`build_skyway` (or :func:`companion.core.skyway_quality.auto_build`, which adapts the
segment band to the city and the drone's range).

Examples
--------
>>> net = default_network()
>>> len(net.nodes)
208
>>> net.segment_length_m(*net.segments[0][:2]) > 0
True
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import networkx as nx

EARTH_RADIUS_M = 6_371_008.8
"""Mean Earth radius (IUGG)."""

FILE_FORMAT = "skyway-network/1"


class SkywayError(ValueError):
    """Base class of skyway network errors."""


class NetworkFileError(SkywayError):
    """A network or street-graph file is missing or malformed."""


class UnknownNodeError(SkywayError, KeyError):
    """A node id that is not in the network."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown node"


class NoPathError(SkywayError):
    """No path joins two nodes."""


def haversine_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Great-circle distance in metres.

    Examples
    --------
    >>> round(haversine_m(40.7, -74.0, 40.8, -74.0))
    11120
    """
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dp = p2 - p1
    dl = math.radians(lon2_deg - lon1_deg)
    h = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2.0 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(h)))


def offset_deg(
    lat_deg: float, lon_deg: float, north_m: float, east_m: float
) -> tuple[float, float]:
    """Move a point by local north/east metres (flat-earth, fine over a city)."""
    dlat = math.degrees(north_m / EARTH_RADIUS_M)
    dlon = math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat_deg))))
    return lat_deg + dlat, lon_deg + dlon


def local_ne_m(
    lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """North/east metres of a point from an origin (equirectangular, fine over a city)."""
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return north, east


@dataclass(frozen=True)
class SkywayNode:
    """A rooftop charging station."""

    node_id: int
    lat_deg: float
    lon_deg: float
    pads: int
    street_node: str = ""


@dataclass(frozen=True)
class SkywayNetwork:
    """An undirected skyway network: nodes and ``(a, b, length_m)`` segments."""

    nodes: tuple[SkywayNode, ...]
    segments: tuple[tuple[int, int, float], ...]
    provenance: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    name: str = field(default="", compare=False)
    """A human name for figures and reports (optional; the file's ``name`` field)."""

    @cached_property
    def graph(self) -> nx.Graph:
        """A ``networkx.Graph`` with node attributes ``pads`` and edge attribute ``length_m``."""
        g = nx.Graph()
        for n in self.nodes:
            g.add_node(n.node_id, pads=n.pads, lat_deg=n.lat_deg, lon_deg=n.lon_deg)
        for a, b, length in self.segments:
            g.add_edge(a, b, length_m=length)
        return g

    @cached_property
    def _by_id(self) -> dict[int, SkywayNode]:
        return {n.node_id: n for n in self.nodes}

    def node(self, node_id: int) -> SkywayNode:
        """The node with ``node_id``; :class:`UnknownNodeError` if absent."""
        try:
            return self._by_id[node_id]
        except KeyError:
            raise UnknownNodeError(f"node {node_id} is not in the skyway network") from None

    def neighbours(self, node_id: int) -> list[int]:
        """Nodes one segment away from ``node_id``, sorted."""
        self.node(node_id)
        return sorted(self.graph.adj[node_id])

    def segment_length_m(self, a: int, b: int) -> float:
        """Length of the segment ``a``-``b``; :class:`NoPathError` if there is none."""
        try:
            return float(self.graph.edges[a, b]["length_m"])
        except KeyError:
            raise NoPathError(f"no segment between nodes {a} and {b}") from None

    def straight_line_m(self, a: int, b: int) -> float:
        """Great-circle distance between two nodes (segment or not)."""
        na, nb = self.node(a), self.node(b)
        return haversine_m(na.lat_deg, na.lon_deg, nb.lat_deg, nb.lon_deg)

    def shortest_path(self, a: int, b: int) -> list[int]:
        """Shortest path by length; :class:`NoPathError` if ``b`` is unreachable."""
        self.node(a)
        self.node(b)
        try:
            path: list[int] = nx.shortest_path(self.graph, a, b, weight="length_m")
        except nx.NetworkXNoPath:
            raise NoPathError(f"node {b} is unreachable from node {a}") from None
        return path

    def path_length_m(self, path: Sequence[int]) -> float:
        """Total length of consecutive segments along ``path``."""
        return sum(self.segment_length_m(a, b) for a, b in itertools.pairwise(path))


# --- street networks -------------------------------------------------------------------------


def _read_rows(path: Path, what: str) -> list[list[str]]:
    if not path.is_file():
        raise NetworkFileError(f"{what} not found: {path}")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            return [row for row in csv.reader(fh) if row]
    except (OSError, UnicodeDecodeError) as exc:
        raise NetworkFileError(f"{path}: cannot read {what}: {exc}") from None


def load_manhattan(folder: Path) -> nx.Graph:
    """Load the Manhattan street graph (``points.csv``, ``edges.csv``, no headers).

    Lengths are great-circle distances between the intersections. Returns an undirected graph
    with node attributes ``lat_deg``, ``lon_deg`` and edge attribute ``length_m``.
    """
    points = _read_rows(folder / "points.csv", "Manhattan points.csv")
    edges = _read_rows(folder / "edges.csv", "Manhattan edges.csv")
    g = nx.Graph()
    for lineno, row in enumerate(points, 1):
        try:
            node, lat, lon = row[0].strip(), float(row[1]), float(row[2])
        except (IndexError, ValueError):
            raise NetworkFileError(
                f"{folder / 'points.csv'}:{lineno}: expected node_id,lat,lon, got {row!r}"
            ) from None
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise NetworkFileError(f"{folder / 'points.csv'}:{lineno}: coordinates out of range")
        g.add_node(node, lat_deg=lat, lon_deg=lon)
    for lineno, row in enumerate(edges, 1):
        try:
            a, b = row[1].strip(), row[2].strip()
        except IndexError:
            raise NetworkFileError(
                f"{folder / 'edges.csv'}:{lineno}: expected edge_id,from,to, got {row!r}"
            ) from None
        if a not in g or b not in g:
            raise NetworkFileError(f"{folder / 'edges.csv'}:{lineno}: unknown node in {row!r}")
        na, nb = g.nodes[a], g.nodes[b]
        g.add_edge(
            a, b, length_m=haversine_m(na["lat_deg"], na["lon_deg"], nb["lat_deg"], nb["lon_deg"])
        )
    if g.number_of_edges() == 0:
        raise NetworkFileError(f"{folder}: street graph has no edges")
    return g


def utm_to_latlon(
    easting_m: float, northing_m: float, zone: int, northern: bool = True
) -> tuple[float, float]:
    """Inverse UTM projection (WGS84; Snyder 1987, eqs. 8-18 ff.), accurate to < 1 m.

    Examples
    --------
    >>> lat, lon = utm_to_latlon(500000.0, 0.0, 31)
    >>> (round(lat, 6), round(lon, 6))
    (0.0, 3.0)
    """
    a = 6378137.0
    f = 1 / 298.257223563
    e2 = f * (2 - f)
    ep2 = e2 / (1 - e2)
    k0 = 0.9996
    x = easting_m - 500000.0
    y = northing_m if northern else northing_m - 10000000.0
    m = y / k0
    mu = m / (a * (1 - e2 / 4 - 3 * e2**2 / 64 - 5 * e2**3 / 256))
    e1 = (1 - math.sqrt(1 - e2)) / (1 + math.sqrt(1 - e2))
    phi1 = (
        mu
        + (3 * e1 / 2 - 27 * e1**3 / 32) * math.sin(2 * mu)
        + (21 * e1**2 / 16 - 55 * e1**4 / 32) * math.sin(4 * mu)
        + (151 * e1**3 / 96) * math.sin(6 * mu)
        + (1097 * e1**4 / 512) * math.sin(8 * mu)
    )
    n1 = a / math.sqrt(1 - e2 * math.sin(phi1) ** 2)
    t1 = math.tan(phi1) ** 2
    c1 = ep2 * math.cos(phi1) ** 2
    r1 = a * (1 - e2) / (1 - e2 * math.sin(phi1) ** 2) ** 1.5
    d = x / (n1 * k0)
    lat = phi1 - (n1 * math.tan(phi1) / r1) * (
        d**2 / 2
        - (5 + 3 * t1 + 10 * c1 - 4 * c1**2 - 9 * ep2) * d**4 / 24
        + (61 + 90 * t1 + 298 * c1 + 45 * t1**2 - 252 * ep2 - 3 * c1**2) * d**6 / 720
    )
    lon = (
        d
        - (1 + 2 * t1 + c1) * d**3 / 6
        + (5 - 2 * c1 + 28 * t1 - 3 * c1**2 + 8 * ep2 + 24 * t1**2) * d**5 / 120
    ) / math.cos(phi1)
    lon0 = math.radians((zone - 1) * 6 - 180 + 3)
    return math.degrees(lat), math.degrees(lon0 + lon)


def load_karduni(path: Path, utm_zone: int, northern: bool = True) -> nx.Graph:
    """Load a Karduni et al. (2016) edge list (``XCoord,YCoord,START_NODE,END_NODE,EDGE,LENGTH``).

    ``XCoord``/``YCoord`` are the UTM coordinates of ``START_NODE``; ``LENGTH`` is in metres.
    Nodes only ever seen as an ``END_NODE`` are dropped with their edges.
    """
    rows = _read_rows(path, "Karduni edge list")
    if not rows:
        raise NetworkFileError(f"{path}: empty edge list")
    header = [h.strip() for h in rows[0]]
    need = ["XCoord", "YCoord", "START_NODE", "END_NODE", "LENGTH"]
    missing = [c for c in need if c not in header]
    if missing:
        raise NetworkFileError(f"{path}: missing column(s) {', '.join(missing)}")
    ix = {c: header.index(c) for c in need}
    coords: dict[str, tuple[float, float]] = {}
    raw_edges: list[tuple[str, str, float]] = []
    for lineno, row in enumerate(rows[1:], 2):
        try:
            start, end = row[ix["START_NODE"]].strip(), row[ix["END_NODE"]].strip()
            x, y = float(row[ix["XCoord"]]), float(row[ix["YCoord"]])
            length = float(row[ix["LENGTH"]])
        except (IndexError, ValueError):
            raise NetworkFileError(f"{path}:{lineno}: malformed row {row!r}") from None
        if not (math.isfinite(length) and length >= 0.0):
            raise NetworkFileError(f"{path}:{lineno}: bad LENGTH {row[ix['LENGTH']]!r}")
        coords.setdefault(start, (x, y))
        raw_edges.append((start, end, length))
    g = nx.Graph()
    for node, (x, y) in coords.items():
        lat, lon = utm_to_latlon(x, y, utm_zone, northern)
        g.add_node(node, lat_deg=lat, lon_deg=lon)
    for a, b, length in raw_edges:
        if a in coords and b in coords and a != b:
            g.add_edge(a, b, length_m=length)
    if g.number_of_edges() == 0:
        raise NetworkFileError(f"{path}: street graph has no usable edges")
    return g


# --- building a skyway network ---------------------------------------------------------------


@dataclass(frozen=True)
class BuildParams:
    """How a skyway network is cut from a street network.

    Nodes are street nodes at least ``min_spacing_m`` apart, drawn at random from the largest
    connected part of the street graph (``sampling="uniform"``, the paper's way) or grown so that
    each new node lies within ``max_segment_m`` of one already chosen (``sampling="connected"``,
    for sparse cities whose uniform sample falls apart into islands). Segments join each node to
    its ``neighbours`` nearest nodes whose straight-line distance lies in
    ``[min_segment_m, max_segment_m]``: drones hop between rooftops a few kilometres apart, so
    that a typical delivery crosses several segments and the battery range matters. Components are
    then joined by their closest pair of nodes so the network is connected.
    """

    n_nodes: int = 208
    min_spacing_m: float = 250.0
    min_segment_m: float = 1500.0
    max_segment_m: float = 3500.0
    neighbours: int = 5
    max_pads: int = 5
    seed: int = 208
    sampling: str = "uniform"

    def check(self) -> None:
        """:class:`SkywayError` naming the first unusable parameter."""
        if self.n_nodes < 2:
            raise SkywayError("a skyway network needs at least 2 nodes")
        if not (math.isfinite(self.min_spacing_m) and self.min_spacing_m >= 0.0):
            raise SkywayError(f"node spacing must be >= 0 m, got {self.min_spacing_m}")
        if not (
            0.0 <= self.min_segment_m < self.max_segment_m and math.isfinite(self.max_segment_m)
        ):
            raise SkywayError(
                f"segment band must satisfy 0 <= min < max, got {self.min_segment_m:g}-"
                f"{self.max_segment_m:g} m"
            )
        if self.neighbours < 1:
            raise SkywayError(f"neighbours per node must be >= 1, got {self.neighbours}")
        if self.max_pads < 1:
            raise SkywayError(f"pads per node must be >= 1, got {self.max_pads}")
        if self.sampling not in ("uniform", "connected"):
            raise SkywayError(f"sampling must be uniform or connected, got {self.sampling!r}")


def _sample_nodes(street: nx.Graph, params: BuildParams, rng: random.Random) -> list[str]:
    candidates = sorted(street.nodes, key=str)
    rng.shuffle(candidates)
    chosen: list[str] = []
    pos: list[tuple[float, float]] = []
    connected = params.sampling == "connected"
    while True:
        left: list[str] = []
        for c in candidates:
            lat, lon = street.nodes[c]["lat_deg"], street.nodes[c]["lon_deg"]
            d = [haversine_m(lat, lon, p[0], p[1]) for p in pos]
            if any(x < params.min_spacing_m for x in d):
                continue
            if connected and pos and min(d) > params.max_segment_m:
                left.append(c)  # may come within reach of a later node: next pass
                continue
            chosen.append(c)
            pos.append((lat, lon))
            if len(chosen) == params.n_nodes:
                return chosen
        if not connected or len(left) == len(candidates):
            break
        candidates = left
    within = f", each within {params.max_segment_m:.0f} m of another" if connected else ""
    raise SkywayError(
        f"street network too small for {params.n_nodes} nodes {params.min_spacing_m:.0f} m apart"
        f"{within} (found {len(chosen)}; try fewer --nodes or a smaller --min-spacing-m)"
    )


def build_skyway(street: nx.Graph, params: BuildParams = BuildParams()) -> SkywayNetwork:
    """Build a connected skyway network of ``params.n_nodes`` rooftop nodes from a street graph.

    Deterministic for a given street graph and ``params.seed``.
    """
    params.check()
    if street.number_of_nodes() == 0:
        raise SkywayError("empty street network")
    largest = max(nx.connected_components(street), key=lambda c: (len(c), min(map(str, c))))
    street = street.subgraph(largest)
    rng = random.Random(params.seed)
    picked = _sample_nodes(street, params, rng)
    latlon = [
        (float(street.nodes[s]["lat_deg"]), float(street.nodes[s]["lon_deg"])) for s in picked
    ]
    n = len(picked)
    dist = [[haversine_m(*latlon[i], *latlon[j]) for j in range(n)] for i in range(n)]
    edges: set[tuple[int, int]] = set()
    for i in range(n):
        ring = [
            j
            for j in range(n)
            if j != i and params.min_segment_m <= dist[i][j] <= params.max_segment_m
        ]
        ring.sort(key=lambda j: (dist[i][j], j))
        for j in ring[: params.neighbours]:
            edges.add((min(i, j), max(i, j)))
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    comps = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: c[0])
    while len(comps) > 1:
        first, rest = comps[0], [x for c in comps[1:] for x in c]
        i, j = min(((a, b) for a in first for b in rest), key=lambda ab: (dist[ab[0]][ab[1]], ab))
        edges.add((min(i, j), max(i, j)))
        g.add_edge(i, j)
        comps = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: c[0])
    nodes = tuple(
        SkywayNode(
            node_id=i,
            lat_deg=round(latlon[i][0], 7),
            lon_deg=round(latlon[i][1], 7),
            pads=rng.randint(1, params.max_pads),
            street_node=str(picked[i]),
        )
        for i in range(n)
    )
    segments = tuple((a, b, round(dist[a][b], 1)) for a, b in sorted(edges))
    return SkywayNetwork(nodes=nodes, segments=segments)


# --- files -----------------------------------------------------------------------------------


def dumps_network(net: SkywayNetwork, provenance: dict[str, Any] | None = None) -> str:
    """Serialise deterministically (sorted keys, fixed rounding): same network, same bytes."""
    doc = {
        "format": FILE_FORMAT,
        "provenance": provenance if provenance is not None else net.provenance,
        "nodes": [
            {
                "id": n.node_id,
                "lat_deg": n.lat_deg,
                "lon_deg": n.lon_deg,
                "pads": n.pads,
                "street_node": n.street_node,
            }
            for n in net.nodes
        ],
        "segments": [[a, b, length] for a, b, length in net.segments],
    }
    if net.name:
        doc["name"] = net.name
    return json.dumps(doc, sort_keys=True, indent=1) + "\n"


MIN_LENGTH_RATIO = 0.99
"""A segment may not be shorter than this share of the great-circle distance of its nodes."""


def validate_network(
    nodes: Sequence[SkywayNode],
    segments: Sequence[tuple[int, int, float]],
    source: str = "<network>",
) -> None:
    """:class:`NetworkFileError` ``"<source>: <problem>"`` for the first problem found.

    Checks: at least one node; unique node ids; latitudes in -90..90 and longitudes in
    -180..180 (finite); at least one pad per node; segments between two known, distinct nodes,
    each pair once (either direction); lengths finite, positive and not below
    :data:`MIN_LENGTH_RATIO` of the great-circle distance between their nodes.
    """
    if not nodes:
        raise NetworkFileError(f"{source}: no nodes")
    by_id: dict[int, SkywayNode] = {}
    for n in nodes:
        if n.node_id in by_id:
            raise NetworkFileError(f"{source}: duplicate node id {n.node_id}")
        by_id[n.node_id] = n
        if not (math.isfinite(n.lat_deg) and -90.0 <= n.lat_deg <= 90.0):
            raise NetworkFileError(
                f"{source}: node {n.node_id} latitude {n.lat_deg} outside -90..90"
            )
        if not (math.isfinite(n.lon_deg) and -180.0 <= n.lon_deg <= 180.0):
            raise NetworkFileError(
                f"{source}: node {n.node_id} longitude {n.lon_deg} outside -180..180"
            )
        if n.pads < 1:
            raise NetworkFileError(f"{source}: node {n.node_id} has {n.pads} pads (need >= 1)")
    seen: set[tuple[int, int]] = set()
    for a, b, length in segments:
        if a not in by_id or b not in by_id:
            unknown = a if a not in by_id else b
            raise NetworkFileError(f"{source}: segment {a}-{b} names unknown node {unknown}")
        if a == b:
            raise NetworkFileError(f"{source}: segment {a}-{b} is a self-loop")
        key = (min(a, b), max(a, b))
        if key in seen:
            raise NetworkFileError(f"{source}: duplicate segment {a}-{b}")
        seen.add(key)
        if not (math.isfinite(length) and length > 0.0):
            raise NetworkFileError(f"{source}: segment {a}-{b} has bad length {length!r}")
        na, nb = by_id[a], by_id[b]
        line = haversine_m(na.lat_deg, na.lon_deg, nb.lat_deg, nb.lon_deg)
        if length < MIN_LENGTH_RATIO * line:
            raise NetworkFileError(
                f"{source}: segment {a}-{b} is {length:.1f} m, shorter than the {line:.1f} m "
                "straight line between its nodes"
            )


def make_network(
    nodes: Iterable[Sequence[float]],
    segments: Iterable[Sequence[float]],
    name: str = "",
    pads: int = 1,
) -> SkywayNetwork:
    """A skyway network from your own rooftops and flight segments.

    Parameters
    ----------
    nodes
        ``(id, lat_deg, lon_deg)`` or ``(id, lat_deg, lon_deg, pads)`` per rooftop; ids are
        integers.
    segments
        ``(a, b)`` (length: the great-circle distance) or ``(a, b, length_m)`` per undirected
        flight segment.
    name
        Shown in figures and written to the network file.
    pads
        Charging pads of nodes given without their own count.

    Raises
    ------
    NetworkFileError
        Whatever :func:`validate_network` finds (unknown nodes, duplicates, ranges, lengths).

    Examples
    --------
    >>> net = make_network(
    ...     [(0, 60.1699, 24.9384, 2), (1, 60.1841, 24.9501), (2, 60.1920, 24.9680, 3)],
    ...     [(0, 1), (1, 2)],
    ...     name="Helsinki rooftops",
    ... )
    >>> net.shortest_path(0, 2), round(net.path_length_m([0, 1, 2]))
    ([0, 1, 2], 3030)
    >>> text = dumps_network(net)
    >>> loads_network(text).segments == net.segments
    True
    >>> make_network([(0, 60.17, 24.94)], [(0, 7)])
    Traceback (most recent call last):
    ...
    companion.core.skyway.NetworkFileError: <network>: segment 0-7 names unknown node 7
    """
    made: list[SkywayNode] = []
    for row in nodes:
        if len(row) not in (3, 4):
            raise NetworkFileError(f"<network>: node {tuple(row)!r} is not (id, lat, lon[, pads])")
        node_pads = int(row[3]) if len(row) == 4 else pads
        made.append(SkywayNode(int(row[0]), float(row[1]), float(row[2]), node_pads))
    by_id = {n.node_id: n for n in made}
    segs: list[tuple[int, int, float]] = []
    for seg in segments:
        if len(seg) not in (2, 3):
            raise NetworkFileError(f"<network>: segment {tuple(seg)!r} is not (a, b[, length_m])")
        a, b = int(seg[0]), int(seg[1])
        if len(seg) == 3:
            length = float(seg[2])
        elif a in by_id and b in by_id:
            na, nb = by_id[a], by_id[b]
            length = round(haversine_m(na.lat_deg, na.lon_deg, nb.lat_deg, nb.lon_deg), 1)
            length = max(length, 0.1)
        else:
            length = 1.0  # validate_network names the unknown node
        segs.append((a, b, length))
    validate_network(made, segs)
    return SkywayNetwork(nodes=tuple(made), segments=tuple(segs), name=name)


def loads_network(text: str, source: str = "<string>") -> SkywayNetwork:
    """Parse a network file's text; :class:`NetworkFileError` names the problem."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise NetworkFileError(f"{source}: not JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
        raise NetworkFileError(f"{source}: not a {FILE_FORMAT} file")
    try:
        nodes = tuple(
            SkywayNode(
                int(d["id"]),
                float(d["lat_deg"]),
                float(d["lon_deg"]),
                int(d["pads"]),
                str(d.get("street_node", "")),
            )
            for d in doc["nodes"]
        )
        segments = tuple((int(s[0]), int(s[1]), float(s[2])) for s in doc["segments"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise NetworkFileError(f"{source}: malformed node or segment ({exc!r})") from None
    validate_network(nodes, segments, source)
    prov = doc.get("provenance", {})
    name = doc.get("name", "")
    return SkywayNetwork(
        nodes=nodes,
        segments=segments,
        provenance=prov if isinstance(prov, dict) else {},
        name=name if isinstance(name, str) else "",
    )


def load_network(path: str | Path) -> SkywayNetwork:
    """Load a network file; :class:`NetworkFileError` if it is missing or malformed."""
    p = Path(path)
    if not p.is_file():
        raise NetworkFileError(f"network file not found: {p}")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise NetworkFileError(f"{p}: cannot read network file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise NetworkFileError(
            f"{p}: not a network JSON file (byte 0x{exc.object[exc.start]:02x} at offset "
            f"{exc.start} is not UTF-8)"
        ) from None
    return loads_network(text, str(p))


DEFAULT_NETWORK_RESOURCE = "skyway_manhattan_208.json"


def default_network() -> SkywayNetwork:
    """The committed default network (208 Manhattan rooftops), embedded as package data."""
    text = resources.files("companion.data").joinpath(DEFAULT_NETWORK_RESOURCE).read_text("utf-8")
    return loads_network(text, DEFAULT_NETWORK_RESOURCE)


def network_or_default(path: str | Path | None) -> SkywayNetwork:
    """``load_network(path)`` when a path is given, else :func:`default_network`."""
    return default_network() if path is None else load_network(path)


def degree_stats(net: SkywayNetwork) -> Iterable[int]:
    """Degrees of all nodes (for ``tools.skyway info``)."""
    return (int(d) for _, d in net.graph.degree())
