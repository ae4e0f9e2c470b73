"""The demo's delivery in memory: ``make demo``'s swarm, scenario and old history, no sockets.

Five companion cores, five mock vehicle cores and a simulated network stepped in simulated time
(:class:`companion.sim.swarm.InMemorySwarm`); prints each leg's route and decision, the
confirmed soft failure and the delivery time on the mission clock, then the wall time.

    python -m tools.swarm_demo [--earlier-flights 4] [--loss 0.1 --dup 0.05 --jitter 0.02]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from companion.cli_common import add_common_options, error_line, setup_logging
from tools._cli import ToolError, run_guarded
from tools.demo import DEFAULT_CONFIG, DEFAULT_SCENARIO, seed_history, write_run_config

PROG = "python -m tools.swarm_demo"


def _run(args: argparse.Namespace) -> int:
    from companion.config import ConfigError, load_config
    from companion.sim.swarm import InMemorySwarm, NetConfig
    from sitl_mock.scenario import ScenarioError, load_scenario, resolve_scenario

    scenario = resolve_scenario(args.scenario)
    if not args.config.is_file():
        raise ToolError(f"--config: no such file {args.config}")
    with tempfile.TemporaryDirectory(prefix="swarm-demo-") as tmp:
        run = Path(tmp)
        cfg_path = run / "swarm.toml"
        write_run_config(args.config, cfg_path, 0, run, scenario.resolve())
        try:
            cfg = load_config(cfg_path)
            sc = load_scenario(scenario)
        except (ConfigError, ScenarioError) as exc:
            raise ToolError(str(exc)) from None
        if args.earlier_flights > 0:
            seed_history(cfg_path, run, args.earlier_flights, lambda s: None)
        t0 = time.monotonic()
        net = NetConfig(loss=args.loss, dup=args.dup, jitter_s=args.jitter, seed=args.seed)
        sw = InMemorySwarm(cfg, sc, speedup=args.speedup, net=net)
        sw.run(args.until)
        sw.close()
        wall = time.monotonic() - t0
    leader = max(sw.drones, key=lambda d: len(sw.core(d).plan.legs))
    plan = sw.core(leader).plan
    for leg in plan.legs:
        print(f"leg {leg.index + 1} {'-'.join(map(str, leg.path))}: {leg.reason}")
    for d in cfg.drone_ids:
        c = sw.core(d).watch.confirmed
        if c is not None and plan.t0_vehicle_s is not None:
            at = c.onset_vehicle_s - plan.t0_vehicle_s
            print(f"drone {d}: soft failure confirmed, x{c.multiplier:.2f} since T+{at:.0f} s")
    downs = [sw.core(d).pilot.landed_vehicle_s for d in cfg.drone_ids]
    if plan.done and plan.t0_vehicle_s is not None and all(x is not None for x in downs):
        last = max(x for x in downs if x is not None) - plan.t0_vehicle_s
        w = cfg.request.window
        on_time = "on time" if w.start_s <= last <= w.end_s else "outside the window"
        print(f"delivered at T+{last:.0f} s ({on_time}, window T+{w.start_s:.0f}-{w.end_s:.0f} s)")
    else:
        print("not delivered")
    print(f"simulated {sw.sim_s:.0f} s of vehicle time in {wall:.1f} s of wall time")
    return 0 if plan.done else 1


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="swarm configuration")
    p.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="mock scenario")
    p.add_argument(
        "--earlier-flights", type=int, default=4, help="earlier flights per drone (4, as the demo)"
    )
    p.add_argument("--speedup", type=float, default=15.0, help="vehicle s per companion s (15)")
    p.add_argument("--until", type=float, default=1500.0, help="simulated-time bound in s")
    p.add_argument("--loss", type=float, default=0.0, help="peer datagram loss (0)")
    p.add_argument("--dup", type=float, default=0.0, help="peer datagram duplication (0)")
    p.add_argument("--jitter", type=float, default=0.0, help="peer delay jitter in s (0)")
    p.add_argument("--seed", type=int, default=0, help="network seed (0)")
    add_common_options(p)
    return p


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    if not (0.0 < args.speedup <= 100.0 and 0.0 <= args.loss < 1.0 and 0.0 <= args.dup <= 1.0):
        error_line(prog, "--speedup must be in (0, 100], --loss in [0, 1), --dup in [0, 1]")
        return 2
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    raise SystemExit(main())
