"""One in-memory delivery under one fault, and what came of it (a :class:`Outcome`)."""

from __future__ import annotations

import dataclasses
import logging
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tools.chaos.faults import Fault, matrix
from tools.demo import DEFAULT_CONFIG, DEFAULT_SCENARIO, seed_history, write_run_config

UNTIL_SIM_S = 1500.0
"""Simulated-time bound of one run (as ``tools.swarm_demo``)."""
SPEEDUP = 15.0
"""Vehicle seconds per companion second (the demo's)."""
EARLIER_FLIGHTS = 4
"""Old-history flights per drone (the demo's)."""

ALERT = re.compile(
    r"lost|silent|fail|refus|reject|reboot|timeout|timed out|abort|error|warn|signature|spoof",
    re.IGNORECASE,
)
"""Words of a progress line that reports a problem."""


@dataclass(frozen=True)
class Outcome:
    """One row of the matrix."""

    fault: str
    what: str
    delivered: str
    """``yes`` (every vehicle stood at the destination: the mock's ground truth), ``partial
    k/n`` or ``no``."""
    companions_done: bool
    """Whether a companion's plan says the delivery is done (what the swarm believes)."""
    on_time: bool
    delivery_s: float | None
    """The last vehicle's arrival at the destination on the mission clock (s since T0)."""
    history_rows: int
    """Feature rows written to the drones' histories in this flight."""
    feature_vectors: int
    """Feature vectors the final companion cores counted."""
    warnings: int
    """WARNING-or-worse log records of the companion, tools and mock loggers."""
    alerts: int
    """Progress lines after the onset that name a problem (:data:`ALERT`)."""
    lines: int
    """Progress lines the companions said after the fault's onset."""
    first_line: str
    """The first alert line after the onset (else the first line, else the first warning)."""
    rejected: int
    """Datagrams and frames the companions counted and dropped (peer + vehicle link)."""
    injected: int
    """Datagrams the fault injected."""
    wall_s: float


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record.getMessage())


def _rejected(sw: Any) -> int:
    n = 0
    for d in sw.drones.values():
        es = d.link.endpoint.stats
        n += es.bad_frames + es.bad_signature + es.unsigned_rejected + es.replayed_signature
        ws = d.peer.node.wire.stats
        n += ws.datagrams_in - ws.accepted
    return int(n)


def run_one(fault: Fault, seed: int = 0, until_sim_s: float = UNTIL_SIM_S) -> Outcome:
    """Fly the demo's delivery in memory under ``fault``.

    Parameters
    ----------
    fault : Fault
        A fresh fault (from :func:`tools.chaos.faults.matrix`).
    seed : int
        The peer network's seed.
    until_sim_s : float
        Simulated-time bound.
    """
    from companion.config import load_config
    from companion.sim.faults import ChaosSwarm
    from companion.sim.swarm import NetConfig
    from sitl_mock.scenario import load_scenario

    handler = _Collect()
    loggers = [logging.getLogger(n) for n in ("companion", "sitl_mock", "tools")]
    for lg in loggers:
        lg.addHandler(handler)
    said: list[tuple[float, str]] = []
    t_wall = time.monotonic()
    try:
        with tempfile.TemporaryDirectory(prefix="chaos-") as tmp:
            run = Path(tmp)
            cfg_path = run / "swarm.toml"
            write_run_config(DEFAULT_CONFIG, cfg_path, 0, run, DEFAULT_SCENARIO.resolve())
            cfg = load_config(cfg_path)
            if fault.vehicle_key_hex is not None:
                cfg = dataclasses.replace(cfg, sign_key_hex=fault.vehicle_key_hex)
            seed_history(cfg_path, run, EARLIER_FLIGHTS, lambda s: None)
            net = NetConfig(
                loss=fault.peer_loss, dup=fault.peer_dup, jitter_s=fault.peer_jitter_s, seed=seed
            )
            holder: list[ChaosSwarm] = []

            def say(_d: int, line: str) -> None:
                said.append((holder[0].sim_s if holder else 0.0, line))

            sw = ChaosSwarm(cfg, load_scenario(DEFAULT_SCENARIO), speedup=SPEEDUP, net=net, say=say)
            holder.append(sw)
            try:
                t0, arrived = _fly(sw, fault, until_sim_s)
                return _outcome(
                    sw, fault, cfg, said, handler.records, t0, arrived, time.monotonic() - t_wall
                )
            finally:
                sw.close()
    finally:
        for lg in loggers:
            lg.removeHandler(handler)


def _t0(sw: Any) -> float | None:
    t0s = [sw.core(d).plan.t0_vehicle_s for d in sw.drones]
    known = [t for t in t0s if t is not None]
    return min(known) if known else None


def _fly(sw: Any, fault: Fault, until_sim_s: float) -> tuple[float | None, dict[int, float]]:
    """Step under ``fault``; returns T0 (simulated s) and when each vehicle first stood at the
    destination (simulated s, the mock's ground truth)."""
    t0: float | None = None
    dest = sw.cfg.request.destination_node
    arrived: dict[int, float] = {}
    while sw.sim_s < until_sim_s:
        sw.step()
        if t0 is None:
            t0 = _t0(sw)  # the leader's vehicle clock, = simulated time until a reboot
        for did in sw.drones:
            if did not in arrived and sw.mock.world.node_of(did) == dest:
                arrived[did] = sw.sim_s
        fault.step(sw, None if t0 is None else sw.sim_s - t0)
        live = [d for d in sw.drones.values() if d.alive]
        if not fault.pending and live and all(d.core.finished(sw.mono_s) for d in live):
            break
    return t0, arrived


def _outcome(
    sw: Any,
    fault: Fault,
    cfg: Any,
    said: list[tuple[float, str]],
    warns: list[str],
    t0: float | None,
    arrived: dict[int, float],
    wall: float,
) -> Outcome:
    done = any(sw.core(d).plan.done for d in cfg.drone_ids)
    n = len(cfg.drone_ids)
    if len(arrived) == n:
        delivered = "yes"
    elif arrived:
        delivered = f"partial {len(arrived)}/{n}"
    else:
        delivered = "no"
    last = max(arrived.values()) - t0 if arrived and t0 is not None else None
    w = cfg.request.window
    on_time = delivered == "yes" and last is not None and w.start_s <= last <= w.end_s
    rows = 0
    for d in sw.drones.values():
        if d.history is not None:
            rows += len(d.history.new_history())
    onset = fault.onset_sim_s if fault.onset_sim_s is not None else 0.0
    after = [line for at, line in said if at >= onset] if fault.onset_sim_s is not None else []
    alerts = [line for line in after if ALERT.search(line)]
    first = (alerts or after or warns or [""])[0]
    return Outcome(
        fault=fault.name,
        what=fault.what,
        delivered=delivered,
        companions_done=done,
        on_time=on_time,
        delivery_s=last,
        history_rows=rows,
        feature_vectors=sum(sw.core(d).counters.features for d in cfg.drone_ids),
        warnings=len(warns),
        alerts=len(alerts),
        lines=len(after),
        first_line=first,
        rejected=_rejected(sw),
        injected=sw.injected_peer + sw.injected_vehicle,
        wall_s=wall,
    )


def run_named(name: str, seed: int = 0) -> Outcome:
    """:func:`run_one` for the fault called ``name`` (picklable, for a process pool)."""
    fault = next(f for f in matrix() if f.name == name)
    return run_one(fault, seed)
