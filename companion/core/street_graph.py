"""Street graphs a user brings: OpenStreetMap extracts and plain node/edge CSV files.

Both give the undirected ``networkx.Graph`` that :func:`companion.core.skyway.build_skyway`
cuts a skyway network from: node attributes ``lat_deg``, ``lon_deg``, edge attribute
``length_m``.

* **OpenStreetMap** (``.osm``, ``.osm.bz2``, ``.osm.pbf``, read with pyosmium): the ways a car
  may drive on (the ``highway`` values of :data:`DRIVABLE_HIGHWAYS`, without ``area=yes``,
  ``access=no|private``, ``motor_vehicle=no``, ``motorcar=no`` and private/parking ``service``
  roads, close to OSMnx's "drive" filter). Street nodes are the intersections (a node shared by
  two drivable ways, or met twice by one) and the ways' end points; each edge is the stretch of a
  way between two street nodes, its length the sum of great-circle distances along the way.
* **CSV**: a nodes file ``id,lat,lon`` and an edges file ``from,to[,length_m]`` (a header row is
  optional and recognised by a non-numeric coordinate / length); without a length, the
  great-circle distance between the two nodes is used.

Errors are :class:`~companion.core.skyway.NetworkFileError` naming the file (and line).

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "n.csv").write_text("id,lat,lon\\na,60.17,24.94\\nb,60.18,24.94\\n")
>>> _ = (d / "e.csv").write_text("a,b\\n")
>>> g = load_csv_street_graph(d / "n.csv", d / "e.csv")
>>> round(g.edges["a", "b"]["length_m"])
1112
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from pathlib import Path

import networkx as nx

from companion.core.skyway import NetworkFileError, haversine_m

DRIVABLE_HIGHWAYS = frozenset(
    {
        "motorway",
        "trunk",
        "primary",
        "secondary",
        "tertiary",
        "unclassified",
        "residential",
        "living_street",
        "road",
        "service",
        "motorway_link",
        "trunk_link",
        "primary_link",
        "secondary_link",
        "tertiary_link",
    }
)
"""``highway=*`` values taken as drivable streets."""

_EXCLUDED_SERVICE = frozenset(
    {"parking", "parking_aisle", "driveway", "private", "emergency_access", "drive-through"}
)

OSM_SUFFIXES = (".osm", ".osm.bz2", ".osm.pbf", ".pbf", ".osm.gz")
"""File names :func:`load_street_graph` reads as OpenStreetMap."""


def _is_drivable(tags: dict[str, str]) -> bool:
    hw = tags.get("highway")
    if hw not in DRIVABLE_HIGHWAYS:
        return False
    if tags.get("area") == "yes":
        return False
    if tags.get("access") in ("no", "private"):
        return False
    if tags.get("motor_vehicle") == "no" or tags.get("motorcar") == "no":
        return False
    return not (hw == "service" and tags.get("service") in _EXCLUDED_SERVICE)


def _osm_ways(path: Path) -> Iterator[list[tuple[int, float, float] | None]]:
    """Node lists ``(ref, lat, lon)`` of the drivable ways (``None`` for a missing location)."""
    import osmium

    try:
        fp = osmium.FileProcessor(str(path)).with_locations()
        for obj in fp:
            if not isinstance(obj, osmium.osm.Way):
                continue
            if not _is_drivable({t.k: t.v for t in obj.tags}):
                continue
            yield [
                (int(n.ref), float(n.lat), float(n.lon)) if n.location.valid() else None
                for n in obj.nodes
            ]
    except RuntimeError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise NetworkFileError(f"{path}: cannot read OpenStreetMap data: {first}") from None


def load_osm(path: str | Path) -> nx.Graph:
    """Drivable street graph of an OpenStreetMap file (``.osm``, ``.osm.bz2``, ``.osm.pbf``).

    Node ids are the OSM node ids as strings. Way nodes whose location is missing (an extract
    cut at its border) split the way there. :class:`NetworkFileError` if the file is missing,
    unreadable or holds no drivable street.
    """
    p = Path(path)
    if not p.is_file():
        raise NetworkFileError(f"street graph not found: {p}")
    ways: list[list[tuple[int, float, float]]] = []
    for nodes in _osm_ways(p):
        run: list[tuple[int, float, float]] = []
        for n in nodes:
            if n is None or not (-90.0 <= n[1] <= 90.0 and -180.0 <= n[2] <= 180.0):
                if len(run) >= 2:
                    ways.append(run)
                run = []
            else:
                run.append(n)
        if len(run) >= 2:
            ways.append(run)
    uses: dict[int, int] = {}
    for way in ways:
        for ref, _, _ in way:
            uses[ref] = uses.get(ref, 0) + 1
    g = nx.Graph()
    for way in ways:
        last = 0
        acc = 0.0
        for i in range(1, len(way)):
            acc += haversine_m(way[i - 1][1], way[i - 1][2], way[i][1], way[i][2])
            if i == len(way) - 1 or uses[way[i][0]] >= 2:
                a, b = way[last], way[i]
                if a[0] != b[0]:
                    for ref, lat, lon in (a, b):
                        g.add_node(str(ref), lat_deg=lat, lon_deg=lon)
                    key = (str(a[0]), str(b[0]))
                    if not g.has_edge(*key) or g.edges[key]["length_m"] > acc:
                        g.add_edge(*key, length_m=acc)
                last, acc = i, 0.0
    if g.number_of_edges() == 0:
        raise NetworkFileError(f"{p}: no drivable highway ways in the OpenStreetMap data")
    return g


def _csv_rows(path: Path, what: str) -> list[tuple[int, list[str]]]:
    if not path.is_file():
        raise NetworkFileError(f"{what} not found: {path}")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            return [(i, [c.strip() for c in row]) for i, row in enumerate(csv.reader(fh), 1) if row]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise NetworkFileError(f"{path}: cannot read {what}: {exc}") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _is_header(row: list[str], g: nx.Graph) -> bool:
    """A first edges row naming no node and holding no numbers is a header."""
    if len(row) < 2 or row[0] in g or row[1] in g:
        return False
    return not any(_is_number(c) for c in row)


def load_csv_street_graph(nodes_csv: str | Path, edges_csv: str | Path) -> nx.Graph:
    """Street graph from ``id,lat,lon`` and ``from,to[,length_m]`` CSV files (headers optional).

    Edges listed in both directions collapse into one (the shorter length is kept); self-loops
    are dropped. Errors name the file and line: unknown node ids, coordinates out of range,
    non-positive or non-numeric lengths, duplicate node ids.
    """
    npath, epath = Path(nodes_csv), Path(edges_csv)
    g = nx.Graph()
    rows = _csv_rows(npath, "nodes CSV")
    if rows and len(rows[0][1]) >= 3 and not _is_number(rows[0][1][1]):
        rows = rows[1:]  # header
    for lineno, row in rows:
        try:
            node, lat, lon = row[0], float(row[1]), float(row[2])
        except (IndexError, ValueError):
            raise NetworkFileError(f"{npath}:{lineno}: expected id,lat,lon, got {row!r}") from None
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise NetworkFileError(
                f"{npath}:{lineno}: coordinates out of range (lat {lat}, lon {lon})"
            )
        if node in g:
            raise NetworkFileError(f"{npath}:{lineno}: duplicate node id {node!r}")
        g.add_node(node, lat_deg=lat, lon_deg=lon)
    if g.number_of_nodes() == 0:
        raise NetworkFileError(f"{npath}: no nodes")
    erows = _csv_rows(epath, "edges CSV")
    if erows and _is_header(erows[0][1], g):
        erows = erows[1:]  # header such as "from,to,length_m"
    for lineno, row in erows:
        if len(row) < 2:
            raise NetworkFileError(f"{epath}:{lineno}: expected from,to[,length_m], got {row!r}")
        a, b = row[0], row[1]
        for x in (a, b):
            if x not in g:
                raise NetworkFileError(f"{epath}:{lineno}: unknown node id {x!r}")
        if a == b:
            continue
        na, nb = g.nodes[a], g.nodes[b]
        if len(row) >= 3 and row[2] != "":
            try:
                length = float(row[2])
            except ValueError:
                raise NetworkFileError(f"{epath}:{lineno}: bad length {row[2]!r}") from None
            if not (math.isfinite(length) and length > 0.0):
                raise NetworkFileError(f"{epath}:{lineno}: length must be > 0, got {row[2]}")
        else:
            length = haversine_m(na["lat_deg"], na["lon_deg"], nb["lat_deg"], nb["lon_deg"])
        if not g.has_edge(a, b) or g.edges[a, b]["length_m"] > length:
            g.add_edge(a, b, length_m=length)
    if g.number_of_edges() == 0:
        raise NetworkFileError(f"{epath}: street graph has no edges")
    return g


def is_osm_file(path: str | Path) -> bool:
    """True when the file name ends like an OpenStreetMap extract."""
    name = Path(path).name.lower()
    return any(name.endswith(s) for s in OSM_SUFFIXES)


def load_street_graph(path: str | Path, edges_csv: str | Path | None = None) -> nx.Graph:
    """An OSM file (by its suffix), or a nodes CSV with its ``edges_csv``.

    :class:`NetworkFileError` when a CSV nodes file comes without an edges file.
    """
    if is_osm_file(path):
        return load_osm(path)
    if edges_csv is None:
        raise NetworkFileError(
            f"{path}: not an OpenStreetMap file ({', '.join(OSM_SUFFIXES)}); a nodes CSV "
            "needs its edges CSV (--edges FILE)"
        )
    return load_csv_street_graph(path, edges_csv)
