"""Planned vs flown battery over successive flights while the power curve is learned, in memory.

The mock ArduCopter is made like the real SITL (:data:`tools.bench.envelope.SITL_PARAMS`: 5 m/s,
its climb and descent rates) and its airframe draws ``power_scale`` times the ``paper`` energy
model (the scenario's ``power_scale``, :mod:`sitl_mock.scenario`). One companion flies node 0 →
``--destination`` ``--flights`` times with one history (each flight a new request id, so the
earlier ones are its old history); printed per flight: the battery the composer expected when it
composed the leg, the battery used as the vehicle reported it, their ratio, the power factor the
plan used and the one learned by the end of the flight (:mod:`companion.app.energy_learning`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from companion.cli_common import output
from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from sitl_mock.scenario import load_scenario
from tools._cli import ToolError
from tools.bench.envelope import _config, make_sitl_like

HELP = "planned vs flown battery over flights while a SITL-like mock's power curve is learned"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m tools.bench energy``."""
    parser.add_argument("--destination", type=int, default=18, help="destination node (18)")
    parser.add_argument(
        "--scales", default="1.0,0.42,0.7", help="mock power_scale values (1.0,0.42,0.7)"
    )
    parser.add_argument("--flights", type=int, default=2, help="flights per scale (2)")


def fly(scale: float, destination: int, history: Path, flight: int) -> dict[str, float]:
    """One delivery (request id ``flight``) keeping its history in ``history``."""
    sc = history.parent / f"scenario{flight}.toml"
    sc.write_text(
        'format = "sitl-mock-scenario/1"\n[swarm]\nseed = 4\nstart_node = 0\n'
        f"[[drone]]\nid = 1\npayload_kg = 0.5\npower_scale = {scale}\n"
    )
    text = _config("read", destination, history).replace(
        "[request]\n", f"[request]\nid = {flight}\n"
    )
    sw = InMemorySwarm(loads_config(text, "bench.toml"), load_scenario(sc), speedup=10.0)
    v = sw.vehicles[1]
    make_sitl_like(v)
    sw.run(6000.0, stop=lambda s: s.core(1).finished(s.mono_s))
    sw.close()
    core = sw.core(1)
    if not core.plan.done or not core.leg_times or "battery_pct" not in core.leg_times[0]:
        raise ToolError(
            f"power_scale {scale}: the delivery did not complete (the battery is too small for "
            f"this leg at this draw?): {sw.lines[-1:]}"
        )
    used = core.prediction_log[0].get("energy_fit") or {}  # as the leg was composed
    return {
        "planned_pct": 100.0 - core.prediction_log[0]["expected_battery_pct"][0],
        "flown_pct": 100.0 - float(core.leg_times[0]["battery_pct"]),
        "plan_k": float(used["hover_scale"]) if used.get("model", "none") != "none" else 1.0,
        "learned_k": core.energy_fit.hover_scale,
        "confirmed": 0.0 if core.watch.confirmed is None else 1.0,
    }


def run(args: argparse.Namespace) -> int:
    """Print the figures."""
    try:
        scales = [float(x) for x in str(args.scales).split(",") if x.strip()]
    except ValueError:
        raise ToolError(f"--scales must be numbers, got {args.scales!r}") from None
    if not scales or any(not 0.05 <= s <= 20.0 for s in scales) or not 1 <= args.flights <= 10:
        raise ToolError("--scales must be in 0.05..20 and --flights in 1..10")
    output("power_scale  flight  plan k  plan batt %  flown batt %  planned/flown  learned k"
           "  soft failure")  # fmt: skip
    for scale in scales:
        with tempfile.TemporaryDirectory() as d:
            for k in range(1, args.flights + 1):
                print(f"power_scale {scale:g}: flight {k} ...", file=sys.stderr)
                r = fly(scale, args.destination, Path(d) / "h", k)
                output(
                    f"{scale:11.2f}  {k:6d}  {r['plan_k']:6.2f}  {r['planned_pct']:11.1f}  "
                    f"{r['flown_pct']:12.1f}  {r['planned_pct'] / r['flown_pct']:13.3f}  "
                    f"{r['learned_k']:9.3f}  {'confirmed' if r['confirmed'] else '-':>12}"
                )
    return 0
