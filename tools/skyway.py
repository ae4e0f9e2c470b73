"""``python -m tools.skyway build|info|route``: build skyway networks from street graphs, describe
them, check a request.

Examples::

    python -m tools.skyway build --out companion/data/skyway_manhattan_208.json
    python -m tools.skyway build --street-graph helsinki.osm.pbf --nodes 120 --out hel.json
    python -m tools.skyway build --street-graph nodes.csv --edges edges.csv --out mine.json
    python -m tools.skyway info [--network FILE]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import networkx as nx

from companion.cli_common import add_common_options
from companion.core.energy import LANDING_RESERVE_PCT, get_profile
from companion.core.model import DeliveryWindow, Request
from companion.core.requests import (
    RequestParams,
    generate_requests,
    needs_recharge,
    nominal_delivery_s,
    validate_request,
)
from companion.core.skyway import (
    BuildParams,
    build_skyway,
    dumps_network,
    load_karduni,
    load_manhattan,
    network_or_default,
)
from companion.core.skyway_quality import (
    DEFAULT_RANGE_PAYLOAD_KG,
    NetworkQuality,
    assess,
    auto_build,
    degeneracy_warnings,
)
from companion.core.street_graph import is_osm_file, load_csv_street_graph, load_osm
from companion.paths import data_dir
from tools._cli import ToolError, float_list, run_subcommand, tool_parser

log = logging.getLogger("tools.skyway")

# Karduni cities: file name and UTM zone of its coordinates.
KARDUNI = {"surat": ("Surat_Edgelist.csv", 43), "quanzhou": ("Quanzhou_Edgelist.csv", 50)}


def _street_graph(args: argparse.Namespace) -> tuple[nx.Graph, str, str, str]:
    """The street graph, its origin, its files and the flags naming it in the provenance."""
    if args.street_graph is not None:
        path = Path(args.street_graph)
        if is_osm_file(path):
            if args.edges is not None:
                raise ToolError("--edges is for a nodes CSV, not an OpenStreetMap file")
            street = load_osm(path)
            return (
                street,
                "OpenStreetMap (drivable highway intersections)",
                path.name,
                (f"--street-graph {path.name}"),
            )
        if args.edges is None:
            raise ToolError(
                f"--street-graph {path}: not an OpenStreetMap file (.osm, .osm.bz2, .osm.pbf); "
                "a nodes CSV (id,lat,lon) needs --edges FILE (from,to[,length_m])"
            )
        street = load_csv_street_graph(path, args.edges)
        edges = Path(args.edges).name
        return (
            street,
            "node/edge CSV",
            f"{path.name}, {edges}",
            (f"--street-graph {path.name} --edges {edges}"),
        )
    if args.edges is not None:
        raise ToolError("--edges needs --street-graph NODES.csv")
    source = args.source or "manhattan"
    root = data_dir(args.data)
    if source == "manhattan":
        street = load_manhattan(root / "skyway" / "nyc_manhattan")
        origin = "github.com/wallarelvo/nyc-taxi-analysis @ 6d166f2b (Manhattan road intersections)"
        return street, origin, "skyway/nyc_manhattan/points.csv, edges.csv", f"--source {source}"
    name, zone = KARDUNI[source]
    street = load_karduni(root / "skyway" / "karduni" / name, zone)
    origin = "github.com/DrDisco314/cs330_transportation_networks (Karduni et al. 2016 format)"
    return street, origin, f"skyway/karduni/{name} (UTM zone {zone}N)", f"--source {source}"


def _build_params(args: argparse.Namespace) -> BuildParams:
    params = BuildParams(
        n_nodes=args.nodes,
        min_spacing_m=args.min_spacing_m,
        min_segment_m=round(args.min_segment_km * 1000.0, 3),
        max_segment_m=round(args.max_segment_km * 1000.0, 3),
        neighbours=args.neighbours,
        max_pads=args.max_pads,
        seed=args.seed,
        sampling=args.sampling,
    )
    params.check()
    if not args.payload_kg >= 0.0:
        raise ToolError(f"--payload-kg must be >= 0, got {args.payload_kg}")
    return params


def _flags(args: argparse.Namespace, params: BuildParams) -> str:
    """The command line that rebuilds the file (defaults left out, as before the flags)."""
    d = BuildParams()
    extra = [
        ("--min-spacing-m", params.min_spacing_m, d.min_spacing_m),
        ("--min-segment-km", args.min_segment_km, d.min_segment_m / 1000.0),
        ("--max-segment-km", args.max_segment_km, d.max_segment_m / 1000.0),
        ("--neighbours", params.neighbours, d.neighbours),
        ("--max-pads", params.max_pads, d.max_pads),
        ("--sampling", params.sampling, d.sampling),
        ("--band", args.band, "auto"),
        ("--profile", args.profile, "paper"),
        ("--payload-kg", args.payload_kg, DEFAULT_RANGE_PAYLOAD_KG),
    ]
    return " ".join(
        f"{flag} {value:g}" if isinstance(value, float) else f"{flag} {value}"
        for flag, value, default in extra
        if value != default
    )


def _build(args: argparse.Namespace) -> int:
    params = _build_params(args)
    profile = get_profile(args.profile)
    street, origin, src_files, src_flags = _street_graph(args)
    log.info(
        "street network: %d nodes, %d edges", street.number_of_nodes(), street.number_of_edges()
    )
    if args.band == "auto":
        built = auto_build(street, params, profile, args.payload_kg)
        net, used, quality, steps = built.network, built.params, built.quality, built.steps
    else:
        net, used, steps = build_skyway(street, params), params, ()
        quality = assess(net, profile, args.payload_kg)
    flags = _flags(args, params)
    provenance: dict[str, Any] = {
        "derived_from": origin,
        "files": src_files,
        "tool": "python -m tools.skyway build "
        f"{src_flags} --nodes {args.nodes} --seed {args.seed} "
        + (f"{flags} " if flags else "")
        + "--out FILE",
        "params": {
            "n_nodes": used.n_nodes,
            "min_spacing_m": used.min_spacing_m,
            "min_segment_m": used.min_segment_m,
            "max_segment_m": used.max_segment_m,
            "neighbours": used.neighbours,
            "max_pads": used.max_pads,
            "seed": used.seed,
        },
        "lengths": "great-circle distance between rooftop nodes (metres)",
    }
    if used.sampling != "uniform":
        provenance["params"]["sampling"] = used.sampling
    if steps:
        provenance["band_rule"] = list(steps)
    if args.name:
        net = replace(net, name=args.name)
    text = dumps_network(net, provenance)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}: {len(net.nodes)} nodes, {len(net.segments)} segments")
    for step in steps:
        print(f"adapted: {step}")
    _print_quality(quality)
    joins = [x for _, _, x in net.segments if not used.min_segment_m <= x <= used.max_segment_m]
    if joins:
        print(
            f"joins          {len(joins)} segments outside the band join parts the band left "
            f"apart (up to {max(joins):.0f} m)"
        )
    for w in degeneracy_warnings(quality):
        log.warning("%s", w)
    long_joins = [x for x in joins if x > used.max_segment_m]
    if long_joins:
        log.warning(
            "%d disconnected parts joined by links longer than the band's %.0f m (up to %.0f m)",
            len(long_joins),
            used.max_segment_m,
            max(long_joins),
        )
    return 0


def _print_quality(q: NetworkQuality) -> None:
    print(
        f"segments       {q.segments}: min {q.segment_min_m:.0f} m  mean {q.segment_mean_m:.0f} m"
        f"  max {q.segment_max_m:.0f} m"
    )
    print(f"detour         mean {q.mean_detour:.2f}x  max {q.max_detour:.1f}x the straight line")
    print(
        f"range          {q.range_m:.0f} m at {q.range_payload_kg:g} kg (healthy, landing "
        f"reserve and take-off/landing included); segments beyond it: {q.segments_beyond_range}"
    )
    print(
        f"unservable     {q.unservable_requests} of {q.requests} default requests "
        f"({q.unservable_pct:.1f} %): no route within the most loaded drone's range"
    )


def _fmt_stats(values: Sequence[float], unit: str) -> str:
    return (
        f"min {min(values):.0f}{unit}  mean {statistics.fmean(values):.0f}{unit}  "
        f"median {statistics.median(values):.0f}{unit}  max {max(values):.0f}{unit}"
    )


def _info(args: argparse.Namespace) -> int:
    net = network_or_default(args.network)
    profile = get_profile(args.profile)
    lengths = [s[2] for s in net.segments]
    pads = [n.pads for n in net.nodes]
    degrees = [d for _, d in net.graph.degree()]
    if not lengths:
        raise ToolError("the network has no segments")
    reqs = generate_requests(net, profile, RequestParams(n_requests=args.requests))
    hops = [len(net.shortest_path(r.source_node, r.destination_node)) - 1 for r in reqs]
    recharge = sum(needs_recharge(net, profile, r) for r in reqs)
    via = sum(h > 1 for h in hops)
    print(f"network        {args.network or 'default (embedded Manhattan 208)'}")
    if net.name:
        print(f"name           {net.name}")
    print(f"nodes          {len(net.nodes)}")
    print(f"segments       {len(net.segments)} (undirected)")
    print(f"segment length {_fmt_stats(lengths, ' m')}")
    print(f"pads per node  {_fmt_stats(pads, '')}  total {sum(pads)}")
    print(f"degree         {_fmt_stats(degrees, '')}")
    print(f"requests       {len(reqs)} (default generator, profile {profile.name})")
    if reqs:
        print(f"  hops on the shortest path          {_fmt_stats(hops, '')}")
        print(f"  via at least one intermediate node {100.0 * via / len(reqs):.1f} %")
        print(
            f"  need at least one recharge stop    {100.0 * recharge / len(reqs):.1f} % "
            "(shortest path at base speed as one leg, take-off and landing included, "
            "needs more than one charge, less the "
            f"{LANDING_RESERVE_PCT:.0f} % landing reserve, for the most loaded drone)"
        )
        quality = assess(net, profile, args.payload_kg, n_requests=args.requests)
        print(
            f"  detour ratio (path / straight line) mean {quality.mean_detour:.2f}  "
            f"max {quality.max_detour:.1f}"
        )
        print(
            f"  unservable                         {quality.unservable_pct:.1f} % "
            f"({quality.unservable_requests} requests: no route with every segment within "
            "the most loaded drone's healthy range at the landing reserve)"
        )
        print(
            f"beyond range   {quality.segments_beyond_range} segments (drone range "
            f"{quality.range_m:.0f} m at {quality.range_payload_kg:g} kg, healthy, landing reserve "
            f"and take-off/landing included; longest segment {quality.segment_max_m:.0f} m)"
        )
        for w in degeneracy_warnings(quality):
            log.warning("%s", w)
    return 0


def _route(args: argparse.Namespace) -> int:
    net = network_or_default(args.network)
    profile = get_profile(args.profile)
    packages = tuple(args.packages)
    request = Request(0, args.source, args.destination, packages, DeliveryWindow(0.0, 1e9))
    validate_request(net, profile, request)
    path = net.shortest_path(args.source, args.destination)
    print(f"path      {' -> '.join(map(str, path))} ({len(path) - 1} segments)")
    print(f"distance  {net.path_length_m(path):.0f} m")
    nominal = nominal_delivery_s(net, profile, path, packages)
    print(f"nominal   {nominal:.0f} s at base speed, recharging at every intermediate node")
    print(f"recharge  {'needed' if needs_recharge(net, profile, request) else 'not needed'}")
    return 0


PROG = "python -m tools.skyway"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The ``tools.skyway`` argument parser."""
    parser, sub = tool_parser(prog, __doc__)
    b = sub.add_parser("build", help="build a skyway network from a street network")
    d = BuildParams()
    b.add_argument("--out", required=True, help="network JSON file to write")
    src = b.add_mutually_exclusive_group()
    src.add_argument(
        "--source",
        choices=["manhattan", *KARDUNI],
        default=None,
        help="a street network of the shared data (default manhattan)",
    )
    src.add_argument(
        "--street-graph",
        metavar="FILE",
        help="your own street graph: OpenStreetMap (.osm, .osm.bz2, .osm.pbf) or a nodes CSV "
        "(id,lat,lon) with --edges",
    )
    b.add_argument(
        "--edges", metavar="FILE", help="edges CSV (from,to[,length_m]) of --street-graph"
    )
    b.add_argument("--name", default="", help="network name shown in figures (default: none)")
    b.add_argument("--nodes", type=int, default=d.n_nodes, help="rooftop nodes (default 208)")
    b.add_argument("--seed", type=int, default=d.seed, help="random seed (default 208)")
    b.add_argument(
        "--min-spacing-m",
        type=float,
        default=d.min_spacing_m,
        help="least distance between rooftop nodes (default 250 m)",
    )
    b.add_argument(
        "--min-segment-km",
        type=float,
        default=d.min_segment_m / 1000.0,
        help="segment band, lower end (default 1.5 km)",
    )
    b.add_argument(
        "--max-segment-km",
        type=float,
        default=d.max_segment_m / 1000.0,
        help="segment band, upper end (default 3.5 km)",
    )
    b.add_argument(
        "--neighbours", type=int, default=d.neighbours, help="segments per node (default 5)"
    )
    b.add_argument("--max-pads", type=int, default=d.max_pads, help="pads per node 1..N (5)")
    b.add_argument(
        "--sampling",
        choices=["uniform", "connected"],
        default=d.sampling,
        help="uniform (the paper's) or each node within the band of another (default uniform)",
    )
    b.add_argument(
        "--band",
        choices=["auto", "fixed"],
        default="auto",
        help="auto: adapt the band to the city and the drone's range (docs/composition.md); "
        "fixed: exactly as given, warnings only (default auto)",
    )
    b.add_argument("--profile", default="paper", help="drone profile for the range (paper)")
    b.add_argument(
        "--payload-kg",
        type=float,
        default=DEFAULT_RANGE_PAYLOAD_KG,
        help="payload whose range caps the segments (default 1.5 kg)",
    )
    b.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    b.set_defaults(func=_build)
    i = sub.add_parser("info", help="print statistics of a network")
    i.add_argument("--network", default=None, help="network JSON (default: the embedded one)")
    i.add_argument("--profile", default="paper", help="drone profile (paper, phantom3)")
    i.add_argument("--requests", type=int, default=1700, help="requests to draw (default 1700)")
    i.add_argument(
        "--payload-kg",
        type=float,
        default=DEFAULT_RANGE_PAYLOAD_KG,
        help="payload of the range segments are checked against (default 1.5 kg)",
    )
    i.set_defaults(func=_info)
    r = sub.add_parser("route", help="check a request and print its shortest path")
    r.add_argument("--network", default=None, help="network JSON (default: the embedded one)")
    r.add_argument("--profile", default="paper", help="drone profile (paper, phantom3)")
    r.add_argument("--from", dest="source", type=int, required=True, help="source node id")
    r.add_argument("--to", dest="destination", type=int, required=True, help="destination id")
    r.add_argument("--packages", type=float_list, default=[0.5], help="package kg, comma-separated")
    r.set_defaults(func=_route)
    add_common_options(parser)
    return parser


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    return run_subcommand(build_parser(prog), argv, prog)


if __name__ == "__main__":
    sys.exit(main())
