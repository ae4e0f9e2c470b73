"""``python -m tools.demo``: the live end-to-end demo (what ``make demo`` runs).

Starts, as subprocesses on loopback: a ground monitor in plain-text mode (``groundlink monitor
--plain``), five companions (``companion run``, one per drone) and a mock swarm of five
(``sitl-mock`` with a soft failure injected by the scenario, sped up); the swarm serves one
delivery request across the default skyway network. Then it prints the delivery report (route,
stops, speed decisions with their reasons, predicted versus actual failure times, delivery time
against the window, success and on-time) and writes ``report.json``, every vehicle's tlog, the
ground truth and every process's log under ``runs/<timestamp>/``.

Every process is bounded (``--timeout``) and stopped on exit, failure or Ctrl-C. Ports: vehicle i
sends to its companion on UDP 14540+i-1, the companions talk on 15540+i-1, the ground station
listens on 14550; when one of them is taken, or receives datagrams within 0.3 s (another
swarm's vehicles), another block is chosen and the skip is said (:mod:`tools.demo_ports`;
``--port-offset`` forces one), and the report says which.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from companion import strict_json
from companion.cli_common import add_common_options, error_line, log_message, setup_logging
from companion.paths import runs_dir
from sitl_mock.scenario import SCENARIOS_DIR
from tools._cli import ToolError, run_guarded
from tools.demo_links import describe_links, mock_link_args, pty_link, use_serial
from tools.demo_plan import plan_watch_lines, plan_watch_summary
from tools.demo_ports import GCS_PORT, PEER_BASE, VEHICLE_BASE, choose_offset

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "companion" / "configs"
DEFAULT_CONFIG = CONFIGS / "demo_swarm.toml"
DEFAULT_SCENARIO = SCENARIOS_DIR / "demo.toml"
"""The demo's scenario: the very file ``sitl-mock --scenario demo`` loads."""
WIDTH = 100
"""The report's line width (longer lines are wrapped)."""
RELAYED = ("(leader)", "confirmed", "landed", "leader is me", "round", "complete", "error",
           "lost", "back")  # fmt: skip


def write_run_config(src: Path, dst: Path, offset: int, run_dir: Path, scenario: Path) -> None:
    """The demo configuration with this run's ports, history folder and scenario."""
    text = src.read_text(encoding="utf-8")

    def port(m: re.Match[str]) -> str:
        return f"{m.group(1)}{int(m.group(2)) + offset}"

    def predictor(m: re.Match[str]) -> str:
        p = Path(m.group(1))
        if p.suffix == ".npz" and not p.is_absolute():
            p = (src.resolve().parent / p).resolve()
        return f'predictor = "{p}"'

    text = re.sub(r"(127\.0\.0\.1:)(\d+)", port, text)
    text = re.sub(r"(?m)^history_dir\s*=.*$", f'history_dir = "{run_dir / "history"}"', text)
    text = re.sub(r"(?m)^scenario\s*=.*$", f'scenario = "{scenario}"', text)
    text = re.sub(r'(?m)^predictor\s*=\s*"([^"]*)"', predictor, text)
    dst.write_text(text, encoding="utf-8")


def seed_history(config: Path, run_dir: Path, flights: int, say: Any) -> dict[str, Any]:
    """Each drone's earlier flights (old history) into ``run_dir/history``: flown offline once
    into a cache under ``runs/earlier-flights/`` (keyed by the drones, the flights and the mock's
    signature code), then copied; returns what was done for the report."""
    import hashlib
    import shutil

    from companion.config import load_config
    from sitl_mock import offline, seed

    cfg = load_config(config)
    key = hashlib.sha256()
    key.update(repr([(d.drone_id, d.payload_kg) for d in cfg.drones]).encode())
    key.update(repr((cfg.profile, cfg.telemetry_hz, flights, offline.DEFAULT_SEED)).encode())
    mods = ["sitl_mock/signature.py", "sitl_mock/offline.py", "companion/app/pilot.py"]
    mods += sorted(str(p.relative_to(REPO)) for p in (REPO / "companion/app/flow").glob("*.py"))
    for mod in mods:
        key.update((REPO / mod).read_bytes())
    cache = runs_dir() / "earlier-flights" / key.hexdigest()[:16]
    t0 = time.monotonic()
    res = seed.seed_folder(config, cache, flights=flights, jobs=2)
    flown = sum(r.flown for r in res)
    dst = run_dir / "history"
    dst.mkdir(parents=True, exist_ok=True)
    for d in cfg.drones:
        shutil.copyfile(cache / f"drone{d.drone_id}.sqlite", dst / f"drone{d.drone_id}.sqlite")
    wall = time.monotonic() - t0
    say(
        f"old history: {flights} earlier flights per drone "
        + (f"flown offline in {wall:.1f} s" if flown else f"from the cache ({wall:.1f} s)")
        + f" ({cache.relative_to(REPO) if cache.is_relative_to(REPO) else cache})"
    )
    return {"flights_per_drone": flights, "flown": flown, "wall_s": round(wall, 2),
            "cache": str(cache)}  # fmt: skip


class Proc:
    """A child process whose output goes to a log file (and optionally is relayed)."""

    def __init__(
        self,
        name: str,
        argv: list[str],
        log: Path,
        relay: bool,
        echo: Callable[[str], None] | None = None,
        rewrite: Callable[[str], str] | None = None,
    ) -> None:
        self.name = name
        self.log_path = log
        self._fh = log.open("w", encoding="utf-8")
        self.lines: list[str] = []
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=str(REPO),
            start_new_session=True,
        )
        self.relay = relay
        self.echo = echo or (lambda text: print(text, flush=True))
        self.rewrite = rewrite or (lambda text: text)
        self._t = threading.Thread(target=self._pump, daemon=True)
        self._t.start()

    def _pump(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self._fh.write(line)
            self._fh.flush()
            self.lines.append(line.rstrip("\n"))
            if self.relay:
                self.echo(f"  [{self.name}] {self.rewrite(log_message(line.rstrip()))}")

    def seen(self, text: str) -> bool:
        """Some output line contains ``text``."""
        return any(text in ln for ln in self.lines)

    def stop(self, grace_s: float = 3.0) -> None:
        """SIGINT, then SIGTERM, then SIGKILL (the whole process group)."""
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.p.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.p.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.p.wait(wait)
        self._t.join(1.0)
        self._fh.close()


T0_LINE = re.compile(r"mission clock starts: T\+0 s = vehicle clock (?P<t0>\d+(?:\.\d+)?) s")
"""The leader's line that starts the mission clock (:mod:`companion.app.runtime`)."""
_VEHICLE_T = re.compile(r"\bt=\s*(?P<t>\d+(?:\.\d+)?)s")


def label_vehicle_clock(line: str, t0_vehicle_s: float | None) -> str:
    """A ``sitl-mock`` line with its ``t=150.0s`` (simulated time since the mock started)
    labelled as the vehicle clock, with the mission-clock time once the mission clock runs:
    ``vehicle clock 150 s = T+142 s``."""

    def one(m: re.Match[str]) -> str:
        v = float(m["t"])
        mission = "" if t0_vehicle_s is None else f" = T+{v - t0_vehicle_s:.0f} s"
        return f"vehicle clock {v:.0f} s{mission}"

    return _VEHICLE_T.sub(one, line)


def want_tui(flag: bool, stdin_tty: bool, stdout_tty: bool, term: str | None) -> str | None:
    """Why the live monitor cannot take the terminal (``None``: it can)."""
    if not flag:
        return "not asked for"
    if not (stdin_tty and stdout_tty):
        return "--monitor needs a terminal (stdin and stdout); showing the plain view instead"
    if term in (None, "", "dumb"):
        return "--monitor needs a terminal that can draw (TERM is unset or dumb); plain view"
    return None


class Commentary:
    """The demo's running commentary: always into ``demo.log`` in the run folder, and on stdout
    unless the live monitor holds the terminal (``quiet``)."""

    def __init__(self, path: Path) -> None:
        self._fh = path.open("a", encoding="utf-8")
        self._lock = threading.Lock()
        self.quiet = False

    def __call__(self, text: str) -> None:
        with self._lock:
            if not self._fh.closed:
                self._fh.write(text + "\n")
                self._fh.flush()
            if not self.quiet:
                print(text, flush=True)

    def close(self) -> None:
        """Close the log (later lines go to stdout only)."""
        with self._lock:
            self._fh.close()


def _stop_tui(p: subprocess.Popen[bytes]) -> None:
    """Ask the live monitor to quit (SIGINT lets textual restore the terminal), then insist."""
    for sig, wait in ((signal.SIGINT, 3.0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
        if p.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            p.send_signal(sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(wait)


def _py() -> str:
    return sys.executable


def build_report(run_dir: Path, n: int, meta: dict[str, Any]) -> dict[str, Any]:
    """Assemble the delivery report from the companions' reports and the ground truth."""
    comps: dict[int, dict[str, Any]] = {}
    for i in range(1, n + 1):
        p = run_dir / f"companion{i}.json"
        if p.is_file():
            with contextlib.suppress(ValueError, OSError):
                comps[i] = json.loads(p.read_text())
    truth: dict[str, Any] = {}
    tp = run_dir / "tlogs" / "ground_truth.json"
    if tp.is_file():
        with contextlib.suppress(ValueError, OSError):
            truth = json.loads(tp.read_text())
    if not comps:
        return {"meta": meta, "success": False, "error": "no companion report", "truth": truth}
    best = max(comps.values(), key=lambda c: (len(c["plan"]["legs"]), c["plan"]["done"]))
    plan = best["plan"]
    req = best["request"]
    t0 = plan.get("t0_vehicle_s")
    legs = plan["legs"]
    route = [legs[0]["path"][0]] + [x for leg in legs for x in leg["path"][1:]] if legs else []
    drones_truth = {int(d["sysid"]): d for d in truth.get("drones", [])}
    per_drone = []
    arrivals: list[float] = []
    delivered = 0
    for i in range(1, n + 1):
        c = comps.get(i, {})
        dt = drones_truth.get(i, {})
        true_fail = dt.get("soft_failures", [])
        tf = true_fail[0]["time_s"] - t0 if true_fail and t0 is not None else None
        conf = c.get("confirmed_failure")
        cf = conf["onset_vehicle_s"] - t0 if conf and t0 is not None else None
        pred_at_nodes = []
        for leg in legs:
            preds = leg.get("forecasts") or []
            pr = preds[i - 1] if i - 1 < len(preds) else None
            pred_at_nodes.append(None if pr is None else round(pr[0], 1))
        last: dict[str, Any] = (c.get("legs") or [{}])[-1]
        landed = last.get("landed_vehicle_s")
        at_dest = c.get("legs_done", 0) == len(legs) and plan["done"]
        if at_dest and landed is not None and t0 is not None:
            arrivals.append(landed - t0)
            delivered += 1
        lp = c.get("last_prediction")
        per_drone.append(
            {
                "drone": i,
                "payload_kg": req["packages_kg"][i - 1],
                "true_soft_failure_mission_s": None if tf is None else round(tf, 1),
                "true_multiplier": true_fail[0]["multiplier"] if true_fail else None,
                "confirmed_from_energy_mission_s": None if cf is None else round(cf, 1),
                "confirmed_multiplier": None if not conf else round(conf["multiplier"], 2),
                "composer_ttf_at_each_node_s": pred_at_nodes,
                "model_last_ttf_s": None if not lp else round(lp[0], 1),
                "model_last_uptime_s": None if not lp else round(lp[1], 1),
                "hard_failure_s": dt.get("hard_failure_s"),
                "delivered": bool(at_dest and landed is not None),
                "arrival_mission_s": None if landed is None or t0 is None else landed - t0,
                "cpu_s": c.get("cpu_s"),
                "max_rss_mb": c.get("max_rss_mb"),
            }
        )
    _add_model_predictions(per_drone, comps, legs, t0)
    _add_scenario_times(per_drone, truth, t0)
    legs = _legs_on_the_mission_clock(legs, comps, t0, plan.get("leader", 0))
    w0, w1 = req["window"]
    delivery = max(arrivals) if arrivals else None
    hard = [d["sysid"] for d in truth.get("drones", []) if d.get("hard_failure_s") is not None]
    lost = [int(x) for x in plan.get("lost", [])]
    for d in per_drone:
        d["lost"] = d["drone"] in lost
    success = bool(plan["done"]) and delivered == n and not hard and not lost
    simultaneous = bool(arrivals) and (max(arrivals) - min(arrivals) <= 60.0)
    on_time = success and delivery is not None and w0 <= delivery <= w1 and simultaneous
    rounds = [r for c in comps.values() for r in c.get("rounds", [])]
    return {
        "meta": meta,
        "request": req,
        "composer": best["composer"],
        "predictor": best["predictor"],
        "route": route,
        "stops": max(0, len(legs) - 1),
        "legs": legs,
        "planned_delivery_s": plan["state_time_s"] if plan["done"] else None,
        "delivery_s": delivery,
        "window_s": [w0, w1],
        "success": success,
        "on_time": on_time,
        "drones": per_drone,
        "rounds": rounds,
        "t0_vehicle_s": t0,
        "mission_clock": {
            "label": "T+ s",
            "definition": "seconds since the request's time 0: the leader composed the first leg"
            " at the source; the delivery window is on this clock",
            "t0_vehicle_s": t0,
            "vehicle_clock": "simulated seconds since the mock started (time since boot); the"
            " scenario's at_s is on it",
            "pre_mission_wall_s": None if t0 is None else round(t0 / float(meta["speedup"]), 2),
        },
        "hard_failures": hard,
        "lost": lost,
        "delivery": ("partial" if lost else "complete") if plan["done"] else "not complete",
        "abort": plan.get("extra", {}).get("abort"),
        "readiness": {
            str(i): _readiness_summary(c.get("readiness") or {}) for i, c in sorted(comps.items())
        },
        "plan_watch": plan_watch_summary(comps),
    }


def _readiness_summary(r: dict[str, Any]) -> dict[str, Any]:
    """A companion's readiness record for the report: how long each wait took, the reasons it
    showed, the vehicle changes (reboots, replacements) and why it stopped, if it did."""
    return {
        "waits_s": r.get("waits_s", []),
        "reasons": [x.get("reason", "") for x in r.get("reasons", []) if x.get("reason")],
        "autopilot_text": r.get("autopilot_text", ""),
        "vehicle_changes": [
            f"{c.get('kind')}: {c.get('detail')}" for c in r.get("vehicle_changes", [])
        ],
        "stopped": r.get("stopped"),
    }


def _add_model_predictions(
    per_drone: list[dict[str, Any]], comps: dict[int, dict[str, Any]], legs: list[Any], t0: Any
) -> None:
    """Per drone and composed leg: the failure onset (mission s) the federated model predicted,
    as the leader that composed the leg had it (``"healthy"``: no precursor seen; ``None``: no
    prediction, e.g. at the source before any flight)."""
    from companion.app.learning import HEALTHY_TTF_S

    by_leg: dict[int, dict[str, Any]] = {}
    for c in comps.values():
        for entry in c.get("model_predictions_used") or []:
            by_leg.setdefault(int(entry["leg"]), entry)
    for d in per_drone:
        onsets: list[float | str | None] = []
        for k in range(len(legs)):
            m = by_leg.get(k, {}).get("model", {}).get(str(d["drone"]))
            if m is None or t0 is None or m[0] < 0:
                onsets.append(None)  # no prediction (no flight telemetry yet)
            elif m[0] >= HEALTHY_TTF_S / 2:
                onsets.append("healthy")
            else:
                onsets.append(round(m[2] + m[0] - t0, 1))
        d["model_predicted_onset_at_each_node_mission_s"] = onsets


def _add_scenario_times(per_drone: list[dict[str, Any]], truth: dict[str, Any], t0: Any) -> None:
    """Per drone: the injected soft failure on the vehicle clock (the scenario's ``at_s``)."""
    by = {int(d["sysid"]): d for d in truth.get("drones", [])}
    for d in per_drone:
        sf = by.get(d["drone"], {}).get("soft_failures") or []
        d["true_soft_failure_vehicle_s"] = sf[0]["time_s"] if sf else None


def _legs_on_the_mission_clock(
    legs: list[dict[str, Any]], comps: dict[int, dict[str, Any]], t0: Any, leader: int
) -> list[dict[str, Any]]:
    """The plan's legs with fields added (existing keys unchanged): planned take-off and arrival
    (mission s), the measured take-off (first drone) and landing (last drone) on the mission
    clock, the reason's numbers (:func:`companion.core.compose.wording.parse_reason`) and the
    STATUSTEXT short form the leader sent."""
    from companion.core.compose.base import SpeedPhase, leg_travel_s
    from companion.core.compose.wording import parse_reason, short_decision

    out = []
    for leg in legs:
        k = int(leg["index"])
        travel = leg_travel_s([SpeedPhase(d, v) for d, v in leg["phases"]])
        takeoffs, landings = [], []
        for c in comps.values():
            for f in c.get("legs") or []:
                if int(f.get("leg", -1)) != k or t0 is None:
                    continue
                if f.get("start_vehicle_s") is not None:
                    takeoffs.append(f["start_vehicle_s"] - t0)
                if f.get("landed_vehicle_s") is not None:
                    landings.append(f["landed_vehicle_s"] - t0)
        extra = {
            "planned_takeoff_mission_s": round(leg["expected_arrival_s"] - travel, 1),
            "planned_arrival_mission_s": round(leg["expected_arrival_s"], 1),
            "takeoff_mission_s": round(min(takeoffs), 1) if takeoffs else None,
            "landed_mission_s": round(max(landings), 1) if len(landings) == len(comps) else None,
            "reason_parsed": parse_reason(leg["reason"]),
            "statustext": short_decision(leader, k + 1, tuple(leg["path"]), leg["reason"]),
        }
        out.append({**leg, **extra})
    return out


def offline_replay(run_dir: Path, rep: dict[str, Any]) -> dict[str, Any]:
    """The offline simulator fed the predictions the live leader composed each leg with (and the
    failures confirmed in flight as its truth): does it compose the same legs?"""
    from companion.app.mission import ReplayPredictor
    from companion.config import load_config
    from companion.core.compose import Degradation, make_composer
    from companion.core.energy import PROFILES
    from companion.core.sim import run_mission
    from companion.core.skyway import network_or_default

    cfg = load_config(run_dir / "swarm.toml")
    net = network_or_default(None if cfg.network == "default" else Path(cfg.network))
    prof = PROFILES[cfg.profile]
    legs = rep["legs"]
    recorded = [
        [None if p is None else (float(p[0]), float(p[1])) for p in (leg.get("forecasts") or [])]
        for leg in legs
    ]
    true: list[Degradation | None] = []
    for d in rep["drones"]:
        cf = d["confirmed_from_energy_mission_s"]
        true.append(None if cf is None else Degradation(cf, max(1.0, d["confirmed_multiplier"])))
    res = run_mission(
        make_composer(rep["composer"], net, prof), net, prof, cfg.request,
        ReplayPredictor(recorded), true,
    )  # fmt: skip
    live = [(tuple(x["path"]), x["decision"], tuple(round(v, 6) for _, v in x["phases"]))
            for x in legs]  # fmt: skip
    off = [(leg.path, leg.decision.value, tuple(round(p.speed_m_s, 6) for p in leg.phases))
           for leg in res.legs]  # fmt: skip
    return {"same_legs": live == off, "offline_delivery_s": res.delivery_s,
            "offline_legs": [[list(a), b, list(c)] for a, b, c in off]}  # fmt: skip


_UNIT = re.compile(r"(\d) (s|km/h|kg|%)\b")


def _clock(t: float | None) -> str:
    return "-" if t is None else f"T+{t:.0f} s"


def print_report(rep: dict[str, Any], out: IO[str]) -> None:
    """The human-readable delivery report: every time on the mission clock (``T+`` s), the
    vehicle clock only where labelled."""

    def p(text: str = "", indent: str = "") -> None:
        glued = _UNIT.sub("\\1\xa0\\2", text)  # never break "T+554 s" or "100 km/h"
        wrapped = textwrap.fill(glued, WIDTH, subsequent_indent=indent) if text else ""
        print(wrapped.replace("\xa0", " "), file=out)

    p()
    p("=" * 78)
    p("DELIVERY REPORT")
    p("=" * 78)
    if "request" not in rep:
        p(f"no report: {rep.get('error')}")
        return
    r = rep["request"]
    w0, w1 = rep["window_s"]
    t0 = rep.get("t0_vehicle_s")
    if rep.get("abort"):
        p(f"MISSION ABORTED: {rep['abort']}", "  ")
    for d, rd in sorted((rep.get("readiness") or {}).items()):
        for change in rd.get("vehicle_changes", []):
            p(f"drone {d}: vehicle {change}", "  ")
    speedup = float(rep.get("meta", {}).get("speedup") or 1.0)
    if t0 is not None:
        p(
            f"mission clock: T+0 s is the request's time 0 (the window is on it), when the leader"
            f" composed leg 1 at the source: vehicle clock {t0:.1f} s (simulated time since the"
            f" mock's boot, the clock of the scenario's at_s). The {t0:.1f} s before it"
            f" ({t0 / speedup:.1f} s of wall time at x{speedup:g}) went to the links coming up"
            f" and federated round 1 at the source.",
            "  ",
        )
    p(
        f"request {r['request_id']}: node {r['source_node']} -> {r['destination_node']}, "
        f"packages {', '.join(f'{x:g}' for x in r['packages_kg'])} kg, window "
        f"T+{w0:.0f}-{w1:.0f} s"
    )
    p(f"composer {rep['composer']}, predictor {rep['predictor']}")
    meta = rep.get("meta", {})
    if meta.get("links"):
        vehicles = {int(k): str(v) for k, v in meta["links"].items()}
        p(f"mock autopilot {meta.get('autopilot', 'ardupilot')}; links: "
          f"{describe_links(vehicles)}", "  ")  # fmt: skip
    p(f"route: {' - '.join(map(str, rep['route']))}   ({rep['stops']} stop(s))")
    p("legs (planned, then as flown; the reason the leader gave):")
    for leg in rep["legs"]:
        speeds = " then ".join(f"{v * 3.6:.0f} km/h for {d:.0f} s" for d, v in leg["phases"])
        wait = f", wait {leg['wait_before_s']:.0f} s first" if leg["wait_before_s"] > 0 else ""
        plan = (
            f"planned {_clock(leg.get('planned_takeoff_mission_s'))} -> "
            f"{_clock(leg.get('planned_arrival_mission_s'))}"
        )
        flown = ""
        if leg.get("takeoff_mission_s") is not None:
            landed = _clock(leg.get("landed_mission_s"))
            flown = f", flown {_clock(leg['takeoff_mission_s'])} -> {landed}"
        p(f"  {leg['index'] + 1}. {'-'.join(map(str, leg['path']))}: {speeds} of cruise{wait}; "
          f"{plan}{flown}", "     ")  # fmt: skip
        p(f"     {leg['reason']}", "     ")
        for note in leg.get("corrections", []):
            p(f"     correction: {note}", "     ")
    p("drones (mission clock):")
    nodes = [leg["path"][0] for leg in rep["legs"]]
    for d in rep["drones"]:
        parts = []
        tf = d["true_soft_failure_mission_s"]
        if tf is None:
            parts.append("no failure injected")
        else:
            tv = d.get("true_soft_failure_vehicle_s")
            on_vehicle = "" if tv is None else f" (scenario at_s = vehicle clock {tv:.0f} s)"
            parts.append(f"soft failure x{d['true_multiplier']:g} injected at T+{tf:.0f} s"
                         f"{on_vehicle}")  # fmt: skip
        onsets = d.get("model_predicted_onset_at_each_node_mission_s", [])
        said = [
            f"at node {n}: {'healthy' if x == 'healthy' else f'onset T+{x:.0f} s'}"
            for n, x in zip(nodes, onsets, strict=False)
            if x is not None
        ]
        parts.append("model " + ("; ".join(said) if said else "predicted nothing"))
        used = [
            f"failing {'already at take-off' if x <= 0 else f'{x:.0f} s after take-off'} "
            f"from node {n}"
            for n, x in zip(nodes, d["composer_ttf_at_each_node_s"], strict=False)
            if x is not None
        ]
        if used:
            parts.append("composer acted on: " + "; ".join(used))
        cf = d["confirmed_from_energy_mission_s"]
        if cf is not None:
            parts.append(f"confirmed from energy in flight: x{d['confirmed_multiplier']:g} since "
                         f"T+{cf:.0f} s")  # fmt: skip
        arr = d["arrival_mission_s"]
        parts.append("not at the destination" if arr is None else f"at the destination "
                     f"T+{arr:.0f} s")  # fmt: skip
        p(f"  drone {d['drone']}: " + "; ".join(parts), "     ")
    planned = rep["planned_delivery_s"]
    dl = rep["delivery_s"]
    p(f"delivery: {_clock(dl)} measured ({_clock(planned)} planned), window T+{w0:.0f}-{w1:.0f} s")
    for line in plan_watch_lines(rep.get("plan_watch") or {}):
        p(line, "  ")
    rp = rep.get("offline_replay")
    if rp is not None:
        same = "yes" if rp.get("same_legs") else "NO"
        p(f"offline simulator fed the same predictions: same route and decisions: {same}")
    if rep.get("lost"):
        p(f"delivery partial: drone(s) {', '.join(map(str, rep['lost']))} lost (companion silent"
          " past swarm.peer_lost_s); their packages undelivered")  # fmt: skip
    ok = sum(1 for r in rep["rounds"] if r["ok"])
    p(f"federated rounds: {ok} completed, {len(rep['rounds']) - ok} failed")
    yes = {True: "yes", False: "no"}
    p(f"success: {yes[bool(rep['success'])]}   on time: {yes[bool(rep['on_time'])]}")
    p(f"run folder: {rep['meta']['run_dir']}")


def check_payloads(config: Path, scenario: Path) -> None:
    """The swarm configuration and the mock's scenario must carry the same payloads (the mock
    flies the scenario's, the composer plans with the configuration's)."""
    from companion.config import ConfigError, load_config
    from sitl_mock.scenario import ScenarioError, load_scenario

    try:
        cfg = load_config(config)
        sc = load_scenario(scenario)
    except (ConfigError, ScenarioError) as exc:
        raise ToolError(str(exc)) from None
    for d in cfg.drones:
        mock = sc.drone(d.drone_id).payload_kg
        if abs(mock - d.payload_kg) > 1e-9:
            raise ToolError(
                f"drone {d.drone_id} carries {d.payload_kg:g} kg in {config} but {mock:g} kg in"
                f" the scenario {scenario}; make them equal"
            )


def _run(args: argparse.Namespace) -> int:
    from companion.config import ConfigError, load_config
    from sitl_mock.scenario import resolve_scenario

    args.scenario = resolve_scenario(args.scenario)
    for name in ("config", "scenario"):
        if not getattr(args, name).is_file():
            raise ToolError(f"--{name}: no such file {getattr(args, name)}")
    try:
        n = len(load_config(args.config).drones)
    except ConfigError as exc:
        raise ToolError(str(exc)) from None
    check_payloads(args.config, args.scenario)
    if args.serial_drone is not None and not 1 <= args.serial_drone <= n:
        raise ToolError(f"--serial-drone must be 1..{n} (the configuration has {n} drones)")
    started = time.monotonic()
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = (args.run_dir or (runs_dir() / stamp)).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    port_notes: list[str] = []
    offset = choose_offset(n, args.port_offset, say=port_notes.append)
    cfg_path = run_dir / "swarm.toml"
    write_run_config(args.config, cfg_path, offset, run_dir, args.scenario.resolve())
    serial_link = None
    if args.serial_drone is not None:
        serial_link = pty_link(run_dir, args.serial_drone)
        use_serial(cfg_path, args.serial_drone, serial_link)
    links = {d.drone_id: d.vehicle for d in load_config(cfg_path).drones}
    gcs = GCS_PORT + offset
    out = Commentary(run_dir / "demo.log")
    clock: dict[str, float | None] = {"t0": None}

    def say(text: str) -> None:
        out(f"demo: {text}")

    for note in port_notes:
        say(note)
    say(f"run folder {run_dir}; ports: vehicles {VEHICLE_BASE + offset}+, peers "
        f"{PEER_BASE + offset}+, ground station {gcs}")  # fmt: skip
    say(f"mock autopilot {args.autopilot}; links: {describe_links(links)}")
    why_not = want_tui(
        args.monitor, sys.stdin.isatty(), sys.stdout.isatty(), os.environ.get("TERM")
    )
    if args.monitor and why_not is not None:
        say(why_not)
    procs: list[Proc] = []
    tui: subprocess.Popen[bytes] | None = None
    meta: dict[str, Any] = {
        "run_dir": str(run_dir),
        "speedup": args.speedup,
        "port_offset": offset,
        "ports_skipped": port_notes,
        "started_unix_s": time.time(),
        "scenario": str(args.scenario),
        "live_monitor": why_not is None,
        "autopilot": args.autopilot,
        "links": {str(k): v for k, v in links.items()},
    }
    monitor_argv = [_py(), "-m", "groundlink.cli", "monitor", "--listen",
                    f"udpin:127.0.0.1:{gcs}", "--duration", str(args.timeout + 120.0)]  # fmt: skip
    code = 1
    try:
        if why_not is not None:
            procs.append(Proc("monitor", [*monitor_argv, "--plain"], run_dir / "monitor.log",
                              relay=False))  # fmt: skip
        if args.earlier_flights > 0:
            meta["old_history"] = seed_history(cfg_path, run_dir, args.earlier_flights, say)
        comps = []
        for i in range(1, n + 1):
            argv = [_py(), "-m", "companion.cli", "run", "--config", str(cfg_path), "--drone",
                    str(i), "--run-dir", str(run_dir), "--timeout", str(args.timeout)]  # fmt: skip
            if args.composer:
                argv += ["--composer", args.composer]
            c = Proc(f"companion {i}", argv, run_dir / f"companion{i}.log",
                     relay=bool(args.verbose), echo=out)  # fmt: skip
            comps.append(c)
            procs.append(c)
        say(f"starting {n} companions and the ground monitor")
        t_wait = time.monotonic() + 90.0
        while not all(c.seen("companion up") for c in comps):
            dead = [c for c in comps if c.p.poll() is not None]
            if dead:
                tail = "; ".join(dead[0].lines[-2:])
                raise ToolError(f"{dead[0].name} exited early: {tail}")
            if time.monotonic() > t_wait:
                raise ToolError("the companions did not start within 90 s")
            time.sleep(0.2)
        if why_not is None:
            say("the live ground monitor takes this terminal (q quits it; the delivery goes on"
                " and the report follows); the demo's own lines go to"
                f" {run_dir / 'demo.log'}")  # fmt: skip
            time.sleep(1.5)
            out.quiet = True
            tui = subprocess.Popen(monitor_argv, cwd=str(REPO))
        mock = Proc(
            "sitl-mock",
            [
                _py(),
                "-m",
                "sitl_mock.cli",
                "--swarm",
                str(n),
                "--scenario",
                str(args.scenario.resolve()),
                "--speedup",
                str(args.speedup),
                "--base-port",
                str(VEHICLE_BASE + offset),
                "--gcs",
                f"udpout:127.0.0.1:{gcs}",
                "--record",
                str(run_dir / "tlogs"),
                "--status-every",
                "10",
                "--duration",
                str((args.timeout + 60.0) * args.speedup),
                *mock_link_args(args.serial_drone, serial_link, args.autopilot),
            ],
            run_dir / "sitl_mock.log",
            relay=True,
            echo=out,
            rewrite=lambda line: label_vehicle_clock(line.removeprefix("sitl-mock: "), clock["t0"]),
        )
        procs.append(mock)
        say(f"mock swarm of {n} started at x{args.speedup:g}; flying (times: T+ = mission clock)")
        progress = {c.name: 0 for c in comps}
        deadline = time.monotonic() + args.timeout
        while any(c.p.poll() is None for c in comps):
            for c in comps:  # relay the companions' decisions and events (not every line)
                for ln in c.lines[progress[c.name] :]:
                    m = T0_LINE.search(ln)
                    if m and clock["t0"] is None:
                        clock["t0"] = float(m["t0"])
                    if any(k in ln for k in RELAYED):
                        out(f"  {log_message(ln).removeprefix('companion: ')}")
                progress[c.name] = len(c.lines)
            if tui is not None and out.quiet and tui.poll() is not None:
                out.quiet = False
                say("the live monitor closed; the delivery goes on (the demo's lines meanwhile"
                    f" are in {run_dir / 'demo.log'})")  # fmt: skip
            if mock.p.poll() is not None:
                raise ToolError(f"sitl-mock exited early: {'; '.join(mock.lines[-2:])}")
            if time.monotonic() > deadline:
                raise ToolError(f"the delivery did not finish within {args.timeout:g} s")
            time.sleep(0.2)
        codes = [c.p.returncode for c in comps]
        code = 0 if all(x == 0 for x in codes) else 1
        if tui is not None and tui.poll() is None:
            say("delivery finished; quit the live monitor (q) for the report")
            with contextlib.suppress(subprocess.TimeoutExpired):
                tui.wait(args.timeout + 120.0)
    finally:
        if tui is not None:
            _stop_tui(tui)
        out.quiet = False
        for p in reversed(procs):
            p.stop()
        meta["wall_s"] = time.monotonic() - started
        rep = build_report(run_dir, n, meta)
        if rep.get("legs") and rep.get("success"):
            try:
                rep["offline_replay"] = offline_replay(run_dir, rep)
            except Exception as exc:  # the report must still be written
                rep["offline_replay"] = {"same_legs": False, "error": repr(exc)}
        (run_dir / "report.json").write_text(strict_json.dumps(rep, indent=1, default=str))
        print_report(rep, sys.stdout)
        mon = last_monitor_view(procs[0].lines if procs and procs[0].name == "monitor" else [])
        if mon:
            print("ground monitor (last view):")
            for ln in mon:
                print(f"  {ln}")
        out.close()
        print(f"demo: finished in {meta['wall_s']:.0f} s wall; report {run_dir / 'report.json'}")
    return code if rep.get("success") else 1


def last_monitor_view(lines: Sequence[str]) -> list[str]:
    """The last complete view ``groundlink monitor --plain`` printed: from its last header row
    (``sys  mode ...``) to the end, without the monitor's own exit line."""
    kept = [ln for ln in lines if ln.strip() and not ln.rstrip().endswith(": interrupted")]
    heads = [i for i, ln in enumerate(kept) if ln.lstrip().startswith("sys ")]
    return kept[heads[-1] :] if heads else kept[-8:]


PROG = "python -m tools.demo"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default=None, help="shared data folder (not needed by the live demo)")
    p.add_argument("--speedup", type=float, default=15.0, help="mock speed-up (15)")
    p.add_argument("--timeout", type=float, default=170.0, help="wall-time bound in s (170)")
    p.add_argument("--composer", help="override the composer (default from the config)")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="swarm configuration")
    p.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO,
                   help="mock scenario file or built-in name (default: demo, the file "
                   "sitl-mock --scenario demo flies)")  # fmt: skip
    p.add_argument("--run-dir", type=Path, help="run folder (default runs/<timestamp>)")
    p.add_argument("--port-offset", type=int, help="add this to every port (default: first free)")
    p.add_argument(
        "--earlier-flights",
        type=int,
        default=4,
        help="earlier flights per drone flown offline as old history (4; 0 = none)",
    )
    p.add_argument("--serial-drone", type=int, metavar="N",
                   help="fly drone N's vehicle over a pty serial link (the mock exposes it on a "
                   "pseudo-terminal, that companion uses serial:PATH:921600)")  # fmt: skip
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot",
                   help="the autopilot the mock imitates (ardupilot)")  # fmt: skip
    p.add_argument("--monitor", action="store_true",
                   help="show the live ground monitor (groundlink monitor, textual) in this "
                   "terminal while the swarm flies; the report follows when it is quit (without "
                   "a terminal: the plain view)")  # fmt: skip
    add_common_options(p)  # -v also relays every companion line
    return p


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    if not 0.0 < args.speedup <= 100.0:
        error_line(prog, "--speedup must be in (0, 100]")
        return 2
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    sys.exit(main())
