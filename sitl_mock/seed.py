"""Seeding history stores with earlier flights flown offline (an edge: SQLite files, worker
processes, CPU-time measurement).

Each drone of a swarm configuration flies its planned earlier flights
(:func:`sitl_mock.offline.plan_flights`, :func:`sitl_mock.offline.fly`) into
``DIR/drone<ID>.sqlite``, the file the live companion opens, as flights ``earlier-01``,
``earlier-02``, ... A flight already in the file is skipped (idempotent).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from companion.procpool import process_pool
from sitl_mock.offline import (
    DEFAULT_FLIGHT_S,
    DEFAULT_SEED,
    EPOCH_UNIX_S,
    EarlierFlight,
    fly,
    plan_flights,
)

if TYPE_CHECKING:
    from companion.predict.predictor import History


class SeedError(ValueError):
    """Bad seeding input (configuration, counts, durations): a one-line message."""


@dataclass(frozen=True)
class SeededDrone:
    """What seeding one drone did."""

    drone_id: int
    flown: int
    skipped: int
    cpu_s: float


def seed_drone(
    out: str, drone_id: int, flights: list[EarlierFlight], profile: str, hz: float
) -> SeededDrone:
    """Fly ``flights`` of one drone into ``out/drone<ID>.sqlite`` (those not there yet)."""
    from companion.store.earlier import finished_flights, write_earlier_flight
    from companion.store.history import FlightHistory

    flown = skipped = 0
    cpu = 0.0
    with FlightHistory.open(Path(out) / f"drone{drone_id}.sqlite", drone_id) as store:
        done = finished_flights(store)
        for f in flights:
            if f.flight_id in done:
                skipped += 1
                continue
            start = time.process_time()
            rec = fly(f, profile, hz)
            cpu += time.process_time() - start
            write_earlier_flight(
                store,
                f.flight_id,
                started_unix_s=EPOCH_UNIX_S - 86400.0 * (len(flights) - f.index),
                duration_s=f.duration_s,
                vectors=rec.vectors,
                energy=rec.energy,
                payload_kg=f.payload_kg,
                onset_s=rec.onset_feature_s,
                multiplier=f.multiplier,
            )
            flown += 1
    return SeededDrone(drone_id, flown, skipped, cpu)


def seed_folder(
    config: Path,
    out: Path,
    *,
    flights: int,
    seed: int = DEFAULT_SEED,
    duration_s: float = DEFAULT_FLIGHT_S,
    jobs: int = 2,
    say: Callable[[str], None] | None = None,
) -> list[SeededDrone]:
    """Seed every drone of ``config`` into ``out``; :class:`SeedError` on bad input."""
    from companion.config import ConfigError, load_config

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise SeedError(str(exc)) from None
    if flights < 1:
        raise SeedError("--flights must be >= 1")
    if not 60.0 <= duration_s <= 3600.0:
        raise SeedError("--duration must be within 60..3600 s")
    out.mkdir(parents=True, exist_ok=True)
    work = [
        (str(out), d.drone_id, plan_flights(d.drone_id, d.payload_kg, flights, seed, duration_s))
        for d in cfg.drones
    ]
    results: list[SeededDrone] = []
    if jobs <= 1 or len(work) == 1:
        for o, d, fl in work:
            results.append(seed_drone(o, d, fl, cfg.profile, cfg.telemetry_hz))
            if say:
                say(f"drone {d}: {results[-1].flown} flown, {results[-1].skipped} already seeded")
    else:
        with process_pool(jobs) as ex:
            futs = [
                ex.submit(seed_drone, o, d, fl, cfg.profile, cfg.telemetry_hz) for o, d, fl in work
            ]
            for fut in futs:
                results.append(fut.result())
                if say:
                    r = results[-1]
                    say(f"drone {r.drone_id}: {r.flown} flown, {r.skipped} already seeded")
    return results


def load_seeded(out: Path, config: Path) -> dict[int, History]:
    """Each drone's old history (labelled, cruise vectors) from a seeded folder."""
    from companion.app.old_history import old_history
    from companion.config import load_config
    from companion.core.energy import PROFILES
    from companion.store.history import FlightHistory

    cfg = load_config(config)
    prof = PROFILES[cfg.profile]
    res = {}
    for d in cfg.drones:
        with FlightHistory.open(out / f"drone{d.drone_id}.sqlite", d.drone_id) as store:
            res[d.drone_id] = old_history(store, prof, d.payload_kg)
    return res
