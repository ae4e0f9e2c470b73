"""``python -m tools.experiments fleet``: K swarms serve a day of orders on one network, sharing
the nodes' pads, first come first served against reservation-aware (``docs/fleet.md``).

Each (pad policy, seed) day is one work item of ``--executor`` (a day is one sequential event
loop, :func:`companion.core.fleet.sim.run_fleet`); seed ``s`` draws the orders' requests, their
arrival times and their true and predicted failures, so both policies serve the same orders
with the same failures. Writes ``OUT/results.json`` (per policy: the seeds' figures and their
mean and spread), ``OUT/orders.csv`` (one row per order, policy and seed) and the figures
``fleet_outcomes.png``, ``pad_wait.png``, ``pad_utilisation.png``, ``throughput.png``.
"""

from __future__ import annotations

import argparse
import csv
import logging
import statistics
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from companion import strict_json
from companion.core.compose import make_composer
from companion.core.energy import get_profile
from companion.core.fleet.arrivals import DAY_S, Order, arrival_times_s, parse_arrivals
from companion.core.fleet.sim import PAD_POLICIES, FleetConfig, FleetResult, run_fleet
from companion.core.requests import RequestParams, generate_requests, nominal_delivery_s
from companion.core.sim import FailureModel, FailureScenario, draw_scenario
from companion.core.skyway import SkywayError, network_or_default
from tools._cli import ToolError, request_progress
from tools.executors import add_executor_arguments, map_ordered, parse_executor

HELP = "K swarms serve a day of orders on shared pads: FCFS vs reservations; results + figures"
_log = logging.getLogger("tools.experiments.fleet")

OUTCOMES = ("on_time", "early", "late", "non_simultaneous", "failed", "rejected")


@dataclass(frozen=True)
class FleetExperiment:
    """Everything a fleet day depends on but its (policy, seed)."""

    n_requests: int = 1700
    swarms: int = 100
    rate_per_h: float | None = None
    network: str | None = None
    approach: str = "heuristic"
    profile: str = "paper"
    turnaround_s: float = 600.0
    reserve_stops: int | None = 1
    failures: FailureModel = field(default_factory=FailureModel)


def run_day(exp: FleetExperiment, item: tuple[str, int]) -> dict[str, Any]:
    """One (policy, seed) day: its summary, per-order rows and per-node utilisation (pure)."""
    policy, seed = item
    net = network_or_default(exp.network)
    profile = get_profile(exp.profile)
    reqs = generate_requests(net, profile, RequestParams(n_requests=exp.n_requests, seed=seed))
    times = arrival_times_s(exp.n_requests, DAY_S, exp.rate_per_h, seed)
    orders = [Order(r, t) for r, t in zip(reqs, times, strict=True)]
    scenarios: list[FailureScenario | None] = []
    for r in reqs:
        if exp.approach == "baseline":
            scenarios.append(None)
            continue
        try:
            path = net.shortest_path(r.source_node, r.destination_node)
            nominal = nominal_delivery_s(net, profile, path, r.packages_kg)
        except SkywayError:
            nominal = 0.0
        scenarios.append(draw_scenario(exp.failures, r, nominal, seed))
    composer = make_composer(exp.approach, net, profile)
    cfg = FleetConfig(
        swarms=exp.swarms,
        pads=policy,
        turnaround_s=exp.turnaround_s,
        reserve_stops=exp.reserve_stops,
    )
    t0 = time.process_time()
    res = run_fleet(orders, scenarios, composer, net, profile, cfg)
    cpu = time.process_time() - t0
    return {
        "policy": policy,
        "seed": seed,
        "cpu_s": round(cpu, 2),
        "summary": summarise_day(res),
        "rows": order_rows(res),
        "utilisation": {str(n): round(u, 5) for n, u in res.utilisation(_span(res)).items()},
    }


def _span(res: FleetResult) -> float:
    return max(DAY_S, res.end_s)


def _outcome_class(outcome: str) -> str:
    return "failed" if outcome in ("hard_failure", "no_route") else outcome


def order_rows(res: FleetResult) -> list[dict[str, Any]]:
    """One row per order (day times in seconds)."""
    return [
        {
            "request_id": o.request_id,
            "swarm": o.swarm,
            "order_s": round(o.order_s, 1),
            "queue_s": round(o.queue_s, 1),
            "delivery_s": None if o.delivery_s is None else round(o.delivery_s, 1),
            "outcome": o.outcome,
            "legs": o.legs,
            "stops": len(o.stops),
            "wait_others_s": round(o.wait_others_s, 1),
            "stop_waits_s": [round(s.wait_others_s, 1) for s in o.stops],
            "node_time_error_s": [round(s.node_s - s.planned_node_s, 1) for s in o.stops],
        }
        for o in res.outcomes
    ]


def summarise_day(res: FleetResult) -> dict[str, Any]:
    """A day's figures: outcomes, throughput, queueing, waiting at pads, pad utilisation."""
    outs = res.outcomes
    counts = dict.fromkeys(OUTCOMES, 0)
    for o in outs:
        counts[_outcome_class(o.outcome)] += 1
    delivered = [o for o in outs if o.success and o.delivery_s is not None]
    stops = [s for o in outs for s in o.stops]
    waits = [s.wait_others_s for s in stops]
    errors = [abs(s.node_s - s.planned_node_s) for s in stops]
    util = res.utilisation(_span(res))
    last = max((o.delivery_s for o in delivered if o.delivery_s is not None), default=0.0)
    return {
        "orders": len(outs),
        **counts,
        "delivered": len(delivered),
        "delivered_in_day": sum(1 for o in delivered if (o.delivery_s or 0.0) <= DAY_S),
        "throughput_per_h": round(len(delivered) / max(last / 3600.0, 1e-9), 2),
        "last_delivery_h": round(last / 3600.0, 2),
        "mean_queue_s": round(_mean([o.queue_s for o in outs if o.dispatch_s is not None]), 2),
        "stops": len(stops),
        "stops_waiting": sum(1 for w in waits if w > 0.5),
        "mean_wait_per_stop_s": round(_mean(waits), 2),
        "p95_wait_per_stop_s": round(_pct(waits, 95.0), 1),
        "max_wait_per_stop_s": round(max(waits, default=0.0), 1),
        "pad_wait_h": round(sum(waits) / 3600.0, 2),
        "mean_abs_node_time_error_s": round(_mean(errors), 2),
        "mean_utilisation": round(_mean(list(util.values())), 4),
        "max_utilisation": round(max(util.values(), default=0.0), 4),
        "busiest_nodes": [n for n, _ in sorted(util.items(), key=lambda kv: -kv[1])[:5]],
    }


def _mean(xs: Sequence[float]) -> float:
    return sum(xs) / len(xs) if xs else 0.0


def _pct(xs: Sequence[float], q: float) -> float:
    if not xs:
        return 0.0
    s = sorted(xs)
    return s[min(len(s) - 1, round((len(s) - 1) * q / 100.0))]


def spread(days: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per numeric figure: mean, sample sd (0 with one seed), min and max over the seeds."""
    out: dict[str, Any] = {}
    for key, v0 in days[0]["summary"].items():
        if not isinstance(v0, int | float):
            continue
        xs = [float(d["summary"][key]) for d in days]
        out[key] = {
            "mean": round(statistics.fmean(xs), 4),
            "sd": round(statistics.stdev(xs), 4) if len(xs) > 1 else 0.0,
            "min": min(xs),
            "max": max(xs),
        }
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line flags."""
    d = FleetExperiment()
    parser.add_argument("--swarms", type=int, default=d.swarms, help="swarms in the fleet (100)")
    parser.add_argument("--requests", type=int, default=d.n_requests, help="orders (1700)")
    parser.add_argument(
        "--arrivals",
        default="even",
        help="'even' (spread over the day, default) or 'poisson:RATE' (orders per hour)",
    )
    parser.add_argument("--network", help="skyway network file (default: the embedded 208 nodes)")
    parser.add_argument("--approach", default=d.approach, help="composer (heuristic)")
    parser.add_argument(
        "--pads",
        choices=(*PAD_POLICIES, "both"),
        default="both",
        help="pad policy: fcfs, reserve, or both to compare (default)",
    )
    parser.add_argument("--seed", type=int, default=1700, help="first seed (1700)")
    parser.add_argument("--seeds", type=int, default=1, help="days with seeds SEED.. (1)")
    parser.add_argument(
        "--turnaround-s", type=float, default=d.turnaround_s, help="busy after a delivery (600)"
    )
    parser.add_argument(
        "--reserve-stops",
        default="1",
        help="reserve: planned stops booked ahead, N or 'all' (1: the next stop)",
    )
    parser.add_argument("--profile", default="paper", help="drone profile (paper, phantom3)")
    parser.add_argument("--out", default="results/fleet", help="output folder")
    add_executor_arguments(parser)


def experiment_from_args(args: argparse.Namespace) -> FleetExperiment:
    """Validate the flags (:class:`ToolError` names the bad one)."""
    for name in ("swarms", "requests", "seeds"):
        if getattr(args, name) < 1:
            raise ToolError(f"--{name} must be >= 1, got {getattr(args, name)}")
    ahead = None if args.reserve_stops == "all" else _int_or_none(args.reserve_stops)
    if args.reserve_stops != "all" and (ahead is None or ahead < 1):
        raise ToolError(f"--reserve-stops must be 'all' or >= 1, got {args.reserve_stops!r}")
    if not args.turnaround_s >= 0.0:
        raise ToolError(f"--turnaround-s must be >= 0, got {args.turnaround_s}")
    try:
        rate = parse_arrivals(args.arrivals)
        net = network_or_default(args.network)
        profile = get_profile(args.profile)
        make_composer(args.approach, net, profile)
    except (KeyError, ValueError) as exc:
        raise ToolError(str(exc.args[0] if exc.args else exc)) from None
    return FleetExperiment(
        n_requests=args.requests,
        swarms=args.swarms,
        rate_per_h=rate,
        network=args.network,
        approach=args.approach,
        profile=args.profile,
        turnaround_s=args.turnaround_s,
        reserve_stops=ahead,
    )


def _int_or_none(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def run(args: argparse.Namespace) -> int:
    """Entry point of ``python -m tools.experiments fleet``."""
    exp = experiment_from_args(args)
    spec = parse_executor(args.executor, args.workers, args.address)
    policies = PAD_POLICIES if args.pads == "both" else (args.pads,)
    items = [(p, args.seed + i) for i in range(args.seeds) for p in policies]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = request_progress("fleet days")
    start = time.monotonic()
    days = map_ordered(run_day, exp, items, spec, progress)
    wall = time.monotonic() - start
    doc: dict[str, Any] = {
        "config": {**asdict(exp), "pads": list(policies), "seeds": [s for _, s in items]},
        "executor": {"kind": spec.kind, "workers": spec.workers, "address": spec.address},
        "wall_s": round(wall, 1),
        "cpu_s_per_day": {f"{d['policy']}:{d['seed']}": d["cpu_s"] for d in days},
        "policies": {},
    }
    for p in policies:
        mine = [d for d in days if d["policy"] == p]
        doc["policies"][p] = {
            "days": {str(d["seed"]): d["summary"] for d in mine},
            "over_seeds": spread(mine),
        }
    (out / "results.json").write_text(strict_json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    write_orders_csv(days, out / "orders.csv")
    from tools.experiments.fleet_plots import write_fleet_figures

    write_fleet_figures(days, network_or_default(exp.network), exp, out)
    print_table(doc)
    _log.info("wrote %s/results.json, orders.csv and 4 figures in %.0f s", out, wall)
    return 0


def write_orders_csv(days: Sequence[dict[str, Any]], path: Path) -> None:
    """One row per order, policy and seed."""
    cols = ["policy", "seed", "request_id", "swarm", "order_s", "queue_s", "delivery_s"]
    cols += ["outcome", "legs", "stops", "wait_others_s"]
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for d in days:
            for r in d["rows"]:
                w.writerow({"policy": d["policy"], "seed": d["seed"], **r})


def print_table(doc: dict[str, Any]) -> None:
    """The policies' seed means on stdout."""
    keys = ["on_time", "early", "late", "failed", "rejected", "throughput_per_h"]
    keys += ["mean_wait_per_stop_s", "p95_wait_per_stop_s", "mean_utilisation", "max_utilisation"]
    print(f"{'policy':<8} " + " ".join(f"{k:>12.12}" for k in keys))
    for p, block in doc["policies"].items():
        sp = block["over_seeds"]
        print(f"{p:<8} " + " ".join(f"{sp[k]['mean']:>12.4g}" for k in keys))
