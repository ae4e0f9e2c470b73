"""``python -m tools.demo``: the main job end to end (what ``make demo`` runs).

Until the live swarm demo lands, this draws a few requests on the default skyway network and
prints each one's shortest path, nominal delivery time and window.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from companion.core.energy import PAPER_PROFILE
from companion.core.requests import RequestParams, generate_requests, nominal_delivery_s
from companion.core.skyway import default_network
from tools._cli import run_guarded


def _run(args: argparse.Namespace) -> int:
    net = default_network()
    reqs = generate_requests(net, PAPER_PROFILE, RequestParams(n_requests=args.requests))
    print(
        f"{'req':>4} {'route':<28} {'km':>5} {'packages kg':<22} {'nominal s':>9} {'window s':>15}"
    )
    for r in reqs:
        path = net.shortest_path(r.source_node, r.destination_node)
        km = net.path_length_m(path) / 1000.0
        nominal = nominal_delivery_s(net, PAPER_PROFILE, path, r.packages_kg)
        route = "-".join(map(str, path))
        pk = ",".join(f"{p:.2f}" for p in r.packages_kg)
        window = f"{r.window.start_s:.0f}-{r.window.end_s:.0f}"
        print(f"{r.request_id:>4} {route:<28.28} {km:>5.1f} {pk:<22} {nominal:>9.0f} {window:>15}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(prog="python -m tools.demo", description=__doc__)
    parser.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    parser.add_argument("--requests", type=int, default=8, help="requests to show")
    args = parser.parse_args(argv)
    return run_guarded(lambda: _run(args), "tools.demo")


if __name__ == "__main__":
    sys.exit(main())
