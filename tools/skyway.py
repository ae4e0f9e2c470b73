"""``python -m tools.skyway build|info``: build the default skyway network and describe networks.

Examples::

    python -m tools.skyway build --out companion/data/skyway_manhattan_208.json
    python -m tools.skyway info [--network FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

from companion.cli_common import add_common_options, setup_logging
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
from companion.paths import data_dir
from tools._cli import ToolError, float_list, run_guarded, tool_parser

# Karduni cities: file name and UTM zone of its coordinates.
KARDUNI = {"surat": ("Surat_Edgelist.csv", 43), "quanzhou": ("Quanzhou_Edgelist.csv", 50)}


def _build(args: argparse.Namespace) -> int:
    root = data_dir(args.data)
    params = BuildParams(n_nodes=args.nodes, seed=args.seed)
    if args.source == "manhattan":
        folder = root / "skyway" / "nyc_manhattan"
        street = load_manhattan(folder)
        origin = "github.com/wallarelvo/nyc-taxi-analysis @ 6d166f2b (Manhattan road intersections)"
        src_files = "skyway/nyc_manhattan/points.csv, edges.csv"
    else:
        name, zone = KARDUNI[args.source]
        street = load_karduni(root / "skyway" / "karduni" / name, zone)
        origin = "github.com/DrDisco314/cs330_transportation_networks (Karduni et al. 2016 format)"
        src_files = f"skyway/karduni/{name} (UTM zone {zone}N)"
    print(
        f"street network: {street.number_of_nodes()} nodes, {street.number_of_edges()} edges",
        file=sys.stderr,
    )
    net = build_skyway(street, params)
    provenance = {
        "derived_from": origin,
        "files": src_files,
        "tool": "python -m tools.skyway build "
        f"--source {args.source} --nodes {args.nodes} --seed {args.seed} --out FILE",
        "params": {
            "n_nodes": params.n_nodes,
            "min_spacing_m": params.min_spacing_m,
            "min_segment_m": params.min_segment_m,
            "max_segment_m": params.max_segment_m,
            "neighbours": params.neighbours,
            "max_pads": params.max_pads,
            "seed": params.seed,
        },
        "lengths": "great-circle distance between rooftop nodes (metres)",
    }
    text = dumps_network(net, provenance)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}: {len(net.nodes)} nodes, {len(net.segments)} segments")
    return 0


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
    b.add_argument("--out", required=True, help="network JSON file to write")
    b.add_argument("--source", choices=["manhattan", *KARDUNI], default="manhattan")
    b.add_argument("--nodes", type=int, default=208, help="rooftop nodes (default 208)")
    b.add_argument("--seed", type=int, default=208, help="random seed (default 208)")
    b.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    b.set_defaults(func=_build)
    i = sub.add_parser("info", help="print statistics of a network")
    i.add_argument("--network", default=None, help="network JSON (default: the embedded one)")
    i.add_argument("--profile", default="paper", help="drone profile (paper, phantom3)")
    i.add_argument("--requests", type=int, default=1700, help="requests to draw (default 1700)")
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
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    return run_guarded(lambda: int(args.func(args)), f"{prog} {args.command}")


if __name__ == "__main__":
    sys.exit(main())
