"""Planned vs flown on a mock made like the real ArduCopter SITL (issue 17), in memory.

The mock ArduCopter gets the SITL's parameters (WPNAV_SPEED 500 cm/s, WPNAV_ACCEL 100 cm/s²,
WPNAV_SPEED_UP 250, WPNAV_SPEED_DN 150 cm/s) and its top speed (15 m/s: the SITL ``+`` frame's
``15·tan(ANGLE_MAX 45°)``; on the mock's ``paper`` airframe, which reaches 33.3 m/s at 45°,
ANGLE_MAX 2423 cdeg). One companion flies node 0 → 18 (1574 m) in the in-memory swarm (no
sockets, deterministic) with ``swarm.vehicle_limits = "read"`` and then ``"set"``; printed per
run: the envelope read, the planned and the flown top speed, leg time (take-off to landed) and
battery used.

``read`` plans at the 5 m/s the vehicle flies; ``set`` raises WPNAV_SPEED to 2000 cm/s (the
documented maximum) and plans 20 m/s, which this airframe cannot fly: the flown leg is longer
than planned (what issue 17 item 3 has to notice).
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
from sitl_mock.vehicle import Vehicle
from tools._cli import ToolError

HELP = "planned vs flown (speed, leg time, battery) on a SITL-like mock ArduCopter"

SITL_PARAMS = (
    ("WPNAV_SPEED", 500.0),
    ("WPNAV_ACCEL", 100.0),
    ("WPNAV_SPEED_UP", 250.0),
    ("WPNAV_SPEED_DN", 150.0),
    ("ANGLE_MAX", 2423.0),
)
"""The SITL's default parameters, and the lean that gives the ``paper`` airframe its 15 m/s."""

_SCENARIO = """format = "sitl-mock-scenario/1"
[swarm]
seed = 4
start_node = 0
[[drone]]
id = 1
payload_kg = 0.5
"""


def _config(limits: str, destination: int, history: Path) -> str:
    return f"""[swarm]
id = 99
key = "000102030405060708090a0b0c0d0e0f"
composer = "heuristic"
predictor = "model"
cruise_alt_m = 30
history_dir = "{history}"
telemetry_hz = 1
vehicle_limits = "{limits}"
[request]
source = 0
destination = {destination}
window_start_s = 0
window_end_s = 900
[[drone]]
id = 1
payload_kg = 0.5
vehicle = "udpin:127.0.0.1:14540"
peer = "127.0.0.1:15540"
"""


def make_sitl_like(vehicle: Vehicle) -> None:
    """Set :data:`SITL_PARAMS` on a mock ArduCopter vehicle and apply them (rates, cruise
    speed); a refused parameter is a :class:`ToolError`."""
    for name, value in SITL_PARAMS:
        if not vehicle.params.set(name, value):
            raise ToolError(f"the mock refused {name} = {value:g}")
    vehicle._apply_rate_params()
    vehicle.pm.set_speed(vehicle.params.cruise_m_s())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m tools.bench envelope``."""
    parser.add_argument("--destination", type=int, default=18, help="destination node (18)")
    parser.add_argument(
        "--limits", default="read,set", help="vehicle_limits values to run (read,set)"
    )


def fly(limits: str, destination: int) -> dict[str, float | str]:
    """One delivery on the SITL-like mock; the planned and flown figures."""
    with tempfile.TemporaryDirectory() as d:
        sc = Path(d) / "scenario.toml"
        sc.write_text(_SCENARIO)
        cfg = loads_config(_config(limits, destination, Path(d) / "h"), "bench.toml")
        sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0, use_history=False)
        v = sw.vehicles[1]
        make_sitl_like(v)
        top = [0.0]

        def done(s: InMemorySwarm) -> bool:
            top[0] = max(top[0], s.vehicles[1].pm.ground_speed_m_s)
            return s.core(1).plan.done

        sw.run(6000.0, stop=done)
        sw.close()
        core = sw.core(1)
        if not core.plan.done or not core.leg_times:
            raise ToolError(f"{limits}: the delivery did not complete: {sw.lines[-3:]}")
        leg, flown = core.plan.legs[0], core.leg_times[0]
        env = core.vlimits.envelope
        return {
            "limits": limits,
            "envelope": "-" if env is None else env.describe(),
            "planned_speed_m_s": max(s for _, s in leg.phases),
            "flown_speed_m_s": top[0],
            "planned_leg_s": leg.expected_arrival_s - leg.wait_before_s,
            "flown_leg_s": float(flown["landed_vehicle_s"]) - float(flown["start_vehicle_s"]),
            "planned_battery_pct": 100.0 - core.plan.state_battery_pct[0],
            "flown_battery_pct": 100.0 - float(flown["battery_pct"]),
        }


def run(args: argparse.Namespace) -> int:
    """Print the figures."""
    kinds = [k.strip() for k in str(args.limits).split(",") if k.strip()]
    if not kinds or any(k not in ("read", "set") for k in kinds):
        raise ToolError(f"--limits must list read and/or set, got {args.limits!r}")
    output("vehicle_limits  plan m/s  flown m/s  planned s  flown s  flown/planned  "
           "plan batt %  flown batt %")  # fmt: skip
    for k in kinds:
        print(f"flying 0 -> {args.destination} with vehicle_limits = {k!r} ...", file=sys.stderr)
        r = fly(k, args.destination)
        ratio = float(r["flown_leg_s"]) / float(r["planned_leg_s"])
        output(
            f"{k:>14}  {r['planned_speed_m_s']:8.2f}  {r['flown_speed_m_s']:9.2f}  "
            f"{r['planned_leg_s']:9.1f}  {r['flown_leg_s']:7.1f}  {ratio:13.3f}  "
            f"{r['planned_battery_pct']:11.1f}  {r['flown_battery_pct']:12.1f}"
        )
        output(f"{'':>14}  envelope: {r['envelope']}")
    return 0
