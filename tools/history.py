"""``python -m tools.history``: a drone's earlier flights as *old history*, flown offline.

``seed``
    Flies each drone's earlier flights through the sans-IO ``sitl_mock`` vehicle core (no sockets,
    vehicle time, as fast as the CPU goes): take-off, a cruise of a few kilometres with turns at a
    random speed, with (per drone, seeded: non-IID) random soft failures whose wear precursor
    grows before the onset (:mod:`sitl_mock.signature`). The telemetry goes through the very same
    :class:`~companion.features.window.FeatureWindow` and the same SET_MESSAGE_INTERVAL rates as
    the live companion, and the 1-s vectors, energy samples and the failure label (onset on the
    feature clock, multiplier) are written to each drone's
    :class:`~companion.store.history.FlightHistory` SQLite file (``DIR/drone<ID>.sqlite``, the
    file the live companion opens) as flights ``earlier-01``, ``earlier-02``, ... A flight already
    in the file is skipped (idempotent: the rows have natural keys, so nothing is duplicated).
``train``
    Trains the mock-domain initial model (the shipped ``companion/data/predictor_mock.npz``) on the
    seeded flights of a *separate* fleet (``--seed``), so the demo drones' own old history is never
    in it. Deterministic (one torch thread, fixed seed, full batch): byte-identical output.
``show``
    Counts per drone of a seeded folder.
``wcfl``
    WCFL against NCFL in the mock domain (where a failure has a precursor): ``--drones`` drones,
    each with its own seeded non-IID failure parameters (:func:`plan_flights`), fly
    ``--flights`` earlier flights (old history) and ``--current`` later ones (the held-out
    current flights) offline; then :mod:`companion.predict.wcfl`'s protocol (NCFL one shot on the
    old history; WCFL reveals each current flight node by node and every scored row is predicted
    before it is revealed) for ``w = 0`` (control) and each ``--weights``, one fleet and model
    seed per ``--seeds``; writes ``OUT/results.json`` (TTF/uptime MAE, mean +- std over seeds).

Examples::

    python -m tools.history seed --config companion/configs/demo_swarm.toml --flights 4 --out DIR
    python -m tools.history train --config companion/configs/demo_swarm.toml \\
        --out companion/data/predictor_mock.npz
    python -m tools.history show --out DIR
    python -m tools.history wcfl --drones 5 --flights 6 --current 2 --out out/wcfl_mock
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import math
import random
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.cli_common import add_common_options, output, setup_logging
from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2
from tools._cli import ToolError, run_guarded

M = mavlink2
FLIGHT_PREFIX = "earlier-"
PRECURSOR_S = 240.0
"""The fleet's wear precursor (the mock scenario default): the same airframe, the same wear."""
VIBRATION_M_S2 = 0.8
DEFAULT_FLIGHT_S = 240.0
DEFAULT_SEED = 11
TRAIN_SEED = 1001
"""Fleet seed of the shipped mock-domain model (different from the demo's ``DEFAULT_SEED``)."""
STEP_S = 0.1
CRUISE_ALT_M = 30.0
EPOCH_UNIX_S = 1.7e9


@dataclass(frozen=True)
class EarlierFlight:
    """One earlier flight to fly (all times in seconds since take-off)."""

    drone_id: int
    index: int
    seed: int
    payload_kg: float
    duration_s: float
    speed_m_s: float
    heading_rad: float
    leg_m: float
    onset_s: float | None
    multiplier: float
    clock_offset_s: float = 0.0
    """The flight's feature clock starts this long before its take-off (like a live mission's,
    which starts at the first take-off and runs on through the charging stops), so the elapsed
    time the model sees says nothing about the failure."""

    @property
    def flight_id(self) -> str:
        """Flight id in the store."""
        return f"{FLIGHT_PREFIX}{self.index + 1:02d}"


def plan_flights(
    drone_id: int, payload_kg: float, n: int, seed: int, duration_s: float
) -> list[EarlierFlight]:
    """The ``n`` earlier flights of one drone (deterministic in ``seed`` and the drone id).

    Non-IID across drones: each drone has its own failure proneness (0.45-0.95), its own range of
    multipliers and of cruise speeds, drawn from the drone's own generator.
    """
    dr = random.Random(f"tools.history/{seed}/drone/{drone_id}")
    p_fail = dr.uniform(0.45, 0.95)
    k_lo = dr.uniform(1.3, 1.8)
    v_lo = dr.choice((70.0, 80.0, 90.0))
    out = []
    for k in range(n):
        r = random.Random(f"tools.history/{seed}/drone/{drone_id}/flight/{k}")
        fails = r.random() < p_fail if k else True  # every drone has failed at least once
        onset = r.uniform(30.0, duration_s - 15.0) if fails else None
        out.append(
            EarlierFlight(
                drone_id=drone_id,
                index=k,
                seed=r.randrange(1, 2**31),
                payload_kg=payload_kg,
                duration_s=duration_s,
                speed_m_s=r.uniform(v_lo, 120.0) / 3.6,
                heading_rad=r.uniform(0.0, 2.0 * math.pi),
                leg_m=r.uniform(1500.0, 3000.0),
                onset_s=onset,
                multiplier=r.uniform(k_lo, k_lo + 0.6),
                clock_offset_s=r.uniform(0.0, 480.0),
            )
        )
    return out


@dataclass
class FlownFlight:
    """What one earlier flight produced."""

    flight: EarlierFlight
    vectors: list[tuple[float, tuple[float, ...]]]
    energy: list[tuple[float, float, float, float]]  # t, battery %, power W, speed m/s
    onset_feature_s: float | None
    cpu_s: float


_NOT_READ = (
    M.MAVLINK_MSG_ID_HEARTBEAT,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    M.MAVLINK_MSG_ID_VFR_HUD,
    M.MAVLINK_MSG_ID_GPS_RAW_INT,
    M.MAVLINK_MSG_ID_MISSION_CURRENT,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
)
"""Telemetry the live companion receives but the feature window ignores."""


class _Gcs:
    """The companion's side of the link for an offline flight (pymavlink codec, in memory)."""

    def __init__(self, vehicle: Any, sysid: int) -> None:
        self.v = vehicle
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=191)
        self.mav.robust_parsing = True

    def send(self, msg: Any, now_s: float) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.v.receive(bytes(buf), now_s)

    def command(self, now_s: float, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(M.MAVLink_command_long_message(self.v.sysid, 1, command, 0, *p), now_s)

    def reposition(self, now_s: float, lat: float, lon: float, speed: float) -> None:
        self.send(
            M.MAVLink_command_int_message(
                self.v.sysid, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION,
                0, 0, speed, 1, 0, math.nan, round(lat * 1e7), round(lon * 1e7), CRUISE_ALT_M,
            ),
            now_s,
        )  # fmt: skip


def fly(f: EarlierFlight, profile_name: str = "paper", telemetry_hz: float = 2.0) -> FlownFlight:
    """Fly one earlier flight offline and return its 1-s vectors and energy samples."""
    from companion.app.vehicle import telemetry_requests
    from companion.core.energy import PROFILES
    from companion.core.skyway import default_network, offset_deg
    from companion.features.window import FeatureWindow
    from sitl_mock.scenario import DroneSpec, SoftFailureSpec
    from sitl_mock.vehicle import Vehicle, VehicleConfig
    from sitl_mock.world import World

    start = time.process_time()
    net = default_network()
    home = net.node(0)
    takeoff_s = 1.0
    soft = None
    if f.onset_s is not None:
        soft = SoftFailureSpec(
            at_s=takeoff_s + f.onset_s,
            multiplier=f.multiplier,
            precursor_s=PRECURSOR_S,
            precursor_vibration_m_s2=VIBRATION_M_S2,
        )
    spec = DroneSpec(sysid=f.drone_id, payload_kg=f.payload_kg, soft_failure=soft)
    cfg = VehicleConfig(
        sysid=f.drone_id,
        profile=PROFILES[profile_name],
        home_lat_deg=home.lat_deg,
        home_lon_deg=home.lon_deg,
        spec=spec,
        seed=f.seed,
    )
    v = Vehicle(cfg, World(net), epoch_unix_s=EPOCH_UNIX_S)
    gcs = _Gcs(v, f.drone_id)
    origin = takeoff_s - f.clock_offset_s
    win = FeatureWindow(origin_s=origin)
    vectors: list[tuple[float, tuple[float, ...]]] = []
    energy: list[tuple[float, float, float, float]] = []
    for mid, hz in telemetry_requests(telemetry_hz):
        gcs.command(0.0, 511, float(mid), 1e6 / hz)
    for mid in _NOT_READ:  # what the feature window never reads: not produced (faster)
        gcs.command(0.0, 511, float(mid), -1.0)
    heading = f.heading_rad
    stage = "ground"
    wp_n = wp_e = 0.0
    end_s = takeoff_s + f.duration_s
    t = 0.0
    while t < end_s:
        t = round(t + STEP_S, 6)
        if stage == "ground" and t >= takeoff_s:
            gcs.command(t, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            gcs.command(t, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, CRUISE_ALT_M)
            stage = "climb"
        elif stage == "climb" and v.pm.up_m >= CRUISE_ALT_M - 1.0:
            stage = "cruise"
            wp_n, wp_e = v.pm.north_m, v.pm.east_m
        if stage == "cruise" and math.hypot(v.pm.north_m - wp_n, v.pm.east_m - wp_e) < 60.0:
            heading += random.Random(f"{f.seed}/{t}").uniform(-1.2, 1.2)
            wp_n += f.leg_m * math.cos(heading)
            wp_e += f.leg_m * math.sin(heading)
            lat, lon = offset_deg(home.lat_deg, home.lon_deg, wp_n, wp_e)
            gcs.reposition(t, lat, lon, f.speed_m_s)
            gcs.command(t, M.MAV_CMD_DO_CHANGE_SPEED, 1, f.speed_m_s, -1)
        for frame in v.datagrams_to_send(t):
            for msg in gcs.mav.parse_buffer(frame) or []:
                for vec in win.add(msg, t):
                    vectors.append((vec.t_s, tuple(vec.values)))
                if msg.get_type() == "SYS_STATUS" and stage != "ground":
                    bat = decode.sys_status(msg).battery
                    power = bat.power_w if bat.power_w is not None else 0.0  # 0 V: empty pack
                    pct = bat.remaining_pct if bat.remaining_pct is not None else 0.0
                    energy.append((t - origin, pct, power, v.pm.ground_speed_m_s))
    for vec in win.flush():
        vectors.append((vec.t_s, tuple(vec.values)))
    onset = None if f.onset_s is None else f.onset_s + f.clock_offset_s
    return FlownFlight(f, vectors, energy, onset, time.process_time() - start)


def _seed_drone(
    out: str, drone_id: int, flights: list[EarlierFlight], profile: str, hz: float
) -> tuple[int, int, int, float]:
    """Seed one drone's file; returns (drone, flights flown, flights skipped, cpu s)."""
    from companion.features.vectors import FEATURES
    from companion.store.history import EnergySample, FlightHistory

    flown = skipped = 0
    cpu = 0.0
    with FlightHistory.open(Path(out) / f"drone{drone_id}.sqlite", drone_id) as store:
        done = {fi.flight_id for fi in store.flights() if fi.ended_s is not None}
        for f in flights:
            if f.flight_id in done:
                skipped += 1
                continue
            rec = fly(f, profile, hz)
            cpu += rec.cpu_s
            started = EPOCH_UNIX_S - 86400.0 * (len(flights) - f.index)
            with store.batch():
                store.begin_flight(f.flight_id, started)
                for t_s, values in rec.vectors:
                    store.add_features(t_s, values, names=FEATURES)
                for t_s, pct, power, speed in rec.energy:
                    store.add_energy(
                        EnergySample(
                            t_s, pct, power_w=power, speed_m_s=speed, payload_kg=f.payload_kg
                        )
                    )
                if rec.onset_feature_s is not None:
                    store.set_label(rec.onset_feature_s, "soft_failure", f.multiplier)
                store.end_flight(started + f.duration_s)
            flown += 1
    return drone_id, flown, skipped, cpu


def seed_folder(
    config: Path,
    out: Path,
    *,
    flights: int,
    seed: int = DEFAULT_SEED,
    duration_s: float = DEFAULT_FLIGHT_S,
    jobs: int = 2,
    say: Any = None,
) -> list[tuple[int, int, int, float]]:
    """Seed every drone of ``config`` into ``out``; returns per-drone (id, flown, skipped, cpu)."""
    from companion.config import ConfigError, load_config

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise ToolError(str(exc)) from None
    if flights < 1:
        raise ToolError("--flights must be >= 1")
    if not 60.0 <= duration_s <= 3600.0:
        raise ToolError("--duration must be within 60..3600 s")
    out.mkdir(parents=True, exist_ok=True)
    work = [
        (str(out), d.drone_id, plan_flights(d.drone_id, d.payload_kg, flights, seed, duration_s))
        for d in cfg.drones
    ]
    results: list[tuple[int, int, int, float]] = []
    if jobs <= 1 or len(work) == 1:
        for o, d, fl in work:
            results.append(_seed_drone(o, d, fl, cfg.profile, cfg.telemetry_hz))
            if say:
                say(f"drone {d}: {results[-1][1]} flown, {results[-1][2]} already seeded")
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            futs = [
                ex.submit(_seed_drone, o, d, fl, cfg.profile, cfg.telemetry_hz) for o, d, fl in work
            ]
            for fut in futs:
                results.append(fut.result())
                if say:
                    r = results[-1]
                    say(f"drone {r[0]}: {r[1]} flown, {r[2]} already seeded")
    return results


def load_seeded(out: Path, config: Path) -> dict[int, Any]:
    """Each drone's old history (labelled, cruise vectors) from a seeded folder."""
    from companion.app.runtime import old_history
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


def train_model(config: Path, out: Path, work: Path, *, flights: int, epochs: int) -> str:
    """Seed the training fleet (``TRAIN_SEED``) into ``work`` and train the mock-domain model."""
    import numpy as np
    import torch

    from companion.app.learning import MODEL_FEATURES, model_inputs_only
    from companion.predict.predictor import History, Predictor, concat, evaluate

    torch.set_num_threads(1)
    torch.manual_seed(0)
    seed_folder(config, work, flights=flights, seed=TRAIN_SEED, jobs=2)
    hist = concat(list(load_seeded(work, config).values()))
    if hist.n == 0:
        raise ToolError("no training vectors were produced")
    masked = History(model_inputs_only(hist.x), hist.t_s, hist.segment, hist.y, hist.kind)
    model = Predictor.create("mlp", masked, seed=0)
    model.train(masked, epochs=epochs)
    ev = evaluate(model, masked)
    digest = hashlib.sha256(hist.x.tobytes() + hist.y.tobytes()).hexdigest()[:16]
    model.save(
        out,
        provenance={
            "trained_by": "python -m tools.history train",
            "config": str(config.name),
            "fleet_seed": TRAIN_SEED,
            "flights_per_drone": flights,
            "flight_s": DEFAULT_FLIGHT_S,
            "precursor_s": PRECURSOR_S,
            "features": list(MODEL_FEATURES),
            "epochs": epochs,
            "vectors": int(hist.n),
            "data_sha256_16": digest,
        },
    )
    exact = int((hist.kind[:, 0] == 0).sum())
    return (
        f"{out}: mlp on {hist.n} cruise vectors ({exact} exact time-to-failure labels) of "
        f"{flights} flights x {len(load_seeded(work, config))} drones, {epochs} epochs; training "
        f"TTF MAE {ev['ttf_mae_s']:.1f} s, uptime MAE {ev['uptime_mae_s']:.1f} s; "
        f"data {digest}; {int(np.asarray(hist.segment).max()) + 1} flights"
    )


def _fly_as_flights(flights: list[EarlierFlight], name: str) -> list[Any]:
    """Fly ``flights`` and return them as :class:`~companion.features.vectors.Flight` objects
    (``t_s`` since take-off, features outside the mock model's inputs switched off)."""
    import numpy as np

    from companion.app.learning import model_inputs_only
    from companion.features.vectors import Flight

    out = []
    for f in flights:
        rec = fly(f)
        t = np.array([v[0] for v in rec.vectors], dtype=np.float64) - f.clock_offset_s
        x = model_inputs_only(np.array([v[1] for v in rec.vectors], dtype=np.float64))
        out.append(
            Flight(
                name=f"{name}{f.index + 1:02d}-drone{f.drone_id:03d}",
                fault=f"drone{f.drone_id:03d}",
                t_s=t,
                x=x,
                duration_s=float(t.max()),
                onset_s=f.onset_s,
                start_utc=f"{f.index:04d}",
                aircraft=f"drone{f.drone_id:03d}",
            )
        )
    return out


def mock_fleet(
    drones: int, flights: int, current: int, seed: int, duration_s: float, jobs: int = 2
) -> tuple[list[Any], list[Any]]:
    """The old-history flights and the held-out current flights of ``drones`` mock drones.

    Drone ``d`` (1..``drones``) flies :func:`plan_flights`' ``flights + current`` flights with its
    own failure parameters; the first ``flights`` are its old history (fault ``drone<d>``, so
    :func:`companion.predict.wcfl.assign_drones` gives every simulated drone exactly its own
    flights), the last ``current`` its current flights (named ``current<j>-drone<d>``, so
    :func:`companion.predict.wcfl.missions` flies the ``j``-th of every drone together, drone
    ``d`` on client ``d``).
    """
    payloads = (0.5, 0.4, 0.6, 0.3)
    plans = [
        plan_flights(d, payloads[(d - 1) % len(payloads)], flights + current, seed, duration_s)
        for d in range(1, drones + 1)
    ]
    work = [(p[:flights], "earlier") for p in plans] + [(p[flights:], "current") for p in plans]
    if jobs <= 1:
        done = [_fly_as_flights(fl, name) for fl, name in work]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            done = list(ex.map(_fly_as_flights, *zip(*work, strict=True)))
    old = [f for part in done[:drones] for f in part]
    cur = [f for part in done[drones:] for f in part]
    return old, cur


def wcfl_mock(
    *,
    drones: int,
    flights: int,
    current: int,
    weights: Sequence[float],
    seeds: Sequence[int],
    duration_s: float = DEFAULT_FLIGHT_S,
    nodes: int = 3,
    pretrain_rounds: int = 60,
    node_rounds: int = 5,
    local_epochs: int = 50,
    new_history: str = "all",
    protocol: str = "within",
    model: str = "linear",
    jobs: int = 2,
    say: Any = None,
) -> dict[str, Any]:
    """WCFL (``w`` = 0 control and each of ``weights``) against NCFL on mock fleets.

    Seed ``s`` flies fleet ``DEFAULT_SEED + s`` and initialises the models with seed ``s``; the
    figures are the mean and spread over the seeds of the MAE over the scored rows (after node 1,
    each predicted before it is revealed), pooled over the current flights.
    """
    import numpy as np

    from companion.predict.predictor import History, MeanBaseline, evaluate_predictions
    from companion.predict.wcfl import (
        WcflConfig,
        ncfl_result,
        pretrain,
        scored_history,
        simulate_wcfl,
    )

    keys = {"ncfl": None, "w0": 0.0, **{f"w{_fmt_w(w)}": float(w) for w in weights}}
    per: dict[str, list[dict[str, float]]] = {k: [] for k in [*keys, "mean_baseline"]}
    rows: dict[str, list[int]] = {"scored_rows": [], "all_rows": [], "n_ttf": [], "failed": []}
    for s in seeds:
        old, cur = mock_fleet(drones, flights, current, DEFAULT_SEED + s, duration_s, jobs)
        cfg = WcflConfig(
            drones=drones, nodes=nodes, pretrain_rounds=pretrain_rounds, node_rounds=node_rounds,
            local_epochs=local_epochs, kind=model, seed=s, new_history=new_history,
            protocol=protocol,
        )  # fmt: skip
        test = History.from_flights(cur)
        pre = pretrain(old, cfg, scored_history(cur, nodes, protocol))
        for key, w in keys.items():
            res = (
                ncfl_result(pre, cur, cfg)
                if w is None
                else simulate_wcfl(pre, cur, weight=w, cfg=cfg)
            )
            sc = res.scored
            part = History(test.x[sc], test.t_s[sc], test.segment[sc], test.y[sc], test.kind[sc])
            m = evaluate_predictions(res.predictions[sc], part)
            per[key].append(m)
        mean = MeanBaseline(History.from_flights(old)).predict_history(part)
        per["mean_baseline"].append(evaluate_predictions(mean, part))
        rows["scored_rows"].append(int(sc.sum()))
        rows["all_rows"].append(int(test.n))
        rows["n_ttf"].append(int(m["n_ttf"]))
        rows["failed"].append(sum(f.onset_s is not None for f in cur))
        if say:
            say(
                f"seed {s}: NCFL TTF MAE {per['ncfl'][-1]['ttf_mae_s']:.2f} s, "
                + ", ".join(f"{k} {per[k][-1]['ttf_mae_s']:.2f}" for k in keys if k != "ncfl")
            )
    out: dict[str, Any] = {
        "source": "mock",
        "config": {
            "drones": drones,
            "old_flights_per_drone": flights,
            "current_flights_per_drone": current,
            "flight_s": duration_s,
            "precursor_s": PRECURSOR_S,
            "nodes": nodes,
            "pretrain_rounds": pretrain_rounds,
            "node_rounds": node_rounds,
            "local_epochs": local_epochs,
            "model": model,
            "protocol": protocol,
            "seeds": list(seeds),
            "fleet_seeds": [DEFAULT_SEED + s for s in seeds],
            "new_history": new_history,
        },
        "scoring": {
            "rows": "legs after the first ('within': current flights after node 1, t > "
            "duration / nodes; 'legs': each drone's 2nd, 3rd, ... current flight), each "
            "predicted before it is flown; mean over seeds, *_std_s = spread over seeds",
            "scored_rows_per_seed": rows["scored_rows"],
            "all_rows_per_seed": rows["all_rows"],
            "exact_ttf_rows_per_seed": rows["n_ttf"],
            "failed_current_flights_per_seed": rows["failed"],
            "current_flights": drones * current,
        },
    }
    for key in [*keys, "mean_baseline"]:
        w = keys.get(key)
        block: dict[str, Any] = {} if w is None else {"weight": w}
        for name in ("ttf_mae_s", "uptime_mae_s", "ttf_censored_violation_s"):
            vals = np.array([m[name] for m in per[key]], dtype=np.float64)
            block[name] = round(float(vals.mean()), 4)
            block[f"{name.removesuffix('_s')}_std_s"] = round(float(vals.std()), 4)
            block[f"{name}_per_seed"] = [round(float(v), 4) for v in vals]
        if w is not None:  # paired with NCFL on the same fleet and seed
            gain = np.array(
                [100.0 * (1.0 - m["ttf_mae_s"] / n["ttf_mae_s"]) for m, n in zip(
                    per[key], per["ncfl"], strict=True)], dtype=np.float64,
            )  # fmt: skip
            block["ttf_gain_over_ncfl_pct"] = round(float(gain.mean()), 2)
            block["ttf_gain_over_ncfl_pct_std"] = round(float(gain.std()), 2)
        out[key] = block
    return out


def _fmt_w(w: float) -> str:
    return str(int(w)) if float(w).is_integer() else str(w)


PROG = "python -m tools.history"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("seed", help="fly each drone's earlier flights into its history store")
    s.add_argument("--config", type=Path, required=True, help="swarm configuration (TOML)")
    s.add_argument("--out", type=Path, required=True, help="history folder (drone<ID>.sqlite)")
    s.add_argument("--flights", type=int, default=4, help="earlier flights per drone (4)")
    s.add_argument("--duration", type=float, default=DEFAULT_FLIGHT_S, help="flight time s (240)")
    s.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"fleet seed ({DEFAULT_SEED})")
    s.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    t = sub.add_parser("train", help="train the shipped mock-domain initial model")
    t.add_argument("--config", type=Path, required=True, help="swarm configuration (TOML)")
    t.add_argument("--out", type=Path, required=True, help="output .npz")
    t.add_argument("--work", type=Path, help="folder for the training fleet's histories")
    t.add_argument("--flights", type=int, default=8, help="flights per drone (8)")
    t.add_argument("--epochs", type=int, default=2000, help="full-batch epochs (2000)")
    w = sub.add_parser("show", help="what a seeded folder holds")
    w.add_argument("--out", type=Path, required=True, help="history folder")
    c = sub.add_parser("wcfl", help="WCFL vs NCFL on mock fleets (failures with a precursor)")
    c.add_argument("--drones", type=int, default=5, help="drones K (5)")
    c.add_argument("--flights", type=int, default=6, help="old-history flights per drone (6)")
    c.add_argument("--current", type=int, default=2, help="current flights per drone (2)")
    c.add_argument("--duration", type=float, default=DEFAULT_FLIGHT_S, help="flight time s (240)")
    c.add_argument("--weights", default="1,2,3,5", help="WCFL weights besides w=0 (1,2,3,5)")
    c.add_argument("--seeds", default="0,1,2", help="fleet + model seeds (0,1,2)")
    c.add_argument("--nodes", type=int, default=3, help="legs of a current mission (3)")
    c.add_argument(
        "--protocol",
        choices=("within", "legs"),
        default="within",
        help="'within' = each current flight cut at the node times (default); 'legs' = each "
        "drone's current flights flown as the legs of one delivery, NODES at a time",
    )
    c.add_argument(
        "--model", choices=("linear", "mlp"), default="linear", help="NCFL/WCFL model (linear)"
    )
    c.add_argument("--pretrain-rounds", type=int, default=60, help="NCFL FedAvg rounds (60)")
    c.add_argument("--node-rounds", type=int, default=5, help="WCFL rounds at every node (5)")
    c.add_argument("--local-epochs", type=int, default=50, help="epochs per round (50)")
    c.add_argument(
        "--new-history",
        choices=("all", "exact"),
        default="all",
        help="WCFL new history: every revealed row (default) or only exact-label rows",
    )
    c.add_argument("--jobs", type=int, default=2, help="worker processes for flying (2)")
    c.add_argument("--out", type=Path, required=True, help="output folder (results.json)")
    add_common_options(p)
    return p


def _run(args: argparse.Namespace) -> int:
    log = logging.getLogger("tools.history")

    def say(text: str) -> None:
        log.info("%s", text)

    if args.cmd == "seed":
        if not args.config.is_file():
            raise ToolError(f"--config: no such file {args.config}")
        t0 = time.monotonic()
        res = seed_folder(
            args.config, args.out, flights=args.flights, seed=args.seed,
            duration_s=args.duration, jobs=args.jobs, say=say,
        )  # fmt: skip
        flown = sum(r[1] for r in res)
        output(
            f"seeded {args.out}: {flown} flights flown, {sum(r[2] for r in res)} already there, "
            f"{sum(r[3] for r in res):.1f} s CPU, {time.monotonic() - t0:.1f} s wall"
        )
        return 0
    if args.cmd == "train":
        if not args.config.is_file():
            raise ToolError(f"--config: no such file {args.config}")
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            work = args.work or Path(tmp)
            output(
                train_model(args.config, args.out, work, flights=args.flights, epochs=args.epochs)
            )
        return 0
    if args.cmd == "wcfl":
        return _run_wcfl(args, say)
    from companion.store.history import FlightHistory

    files = sorted(args.out.glob("drone*.sqlite"))
    if not files:
        raise ToolError(f"--out: no drone<ID>.sqlite in {args.out}")
    for fp in files:
        did = int(fp.stem.removeprefix("drone"))
        with FlightHistory.open(fp, did) as store:
            fl = store.flights()
            fails = len(store.labels("all", kind="soft_failure"))
            output(f"drone {did}: {len(fl)} flights, {fails} soft failures, {store.counts()}")
    return 0


def _run_wcfl(args: argparse.Namespace, say: Any) -> int:
    import json

    import torch

    try:
        weights = [float(w) for w in args.weights.split(",") if w.strip()]
        seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
    except ValueError:
        raise ToolError("--weights / --seeds: comma-separated numbers") from None
    if not weights or any(not 0 < w < 1e6 for w in weights):
        raise ToolError("--weights: need one or more weights > 0")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ToolError("--seeds: need one or more distinct integers")
    for name in ("drones", "flights", "current", "pretrain_rounds", "node_rounds", "local_epochs"):
        if getattr(args, name) < 1:
            raise ToolError(f"--{name.replace('_', '-')} must be >= 1")
    if args.nodes < 2:
        raise ToolError("--nodes must be >= 2")
    if args.protocol == "legs" and not 2 <= args.current <= args.nodes:
        raise ToolError(
            "--protocol legs flies each drone's current flights as one delivery: needs "
            "2 <= --current <= --nodes (the first leg is never scored)"
        )
    if not 60.0 <= args.duration <= 3600.0:
        raise ToolError("--duration must be within 60..3600 s")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    t0 = time.monotonic()
    res = wcfl_mock(
        drones=args.drones, flights=args.flights, current=args.current, weights=weights,
        seeds=seeds, duration_s=args.duration, nodes=args.nodes,
        pretrain_rounds=args.pretrain_rounds, node_rounds=args.node_rounds,
        local_epochs=args.local_epochs, new_history=args.new_history, protocol=args.protocol,
        model=args.model, jobs=args.jobs, say=say,
    )  # fmt: skip
    res["wall_s"] = round(time.monotonic() - t0, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
    for key in ["mean_baseline", "ncfl", "w0", *(f"w{_fmt_w(w)}" for w in weights)]:
        b = res[key]
        gain = (
            f", vs NCFL {b['ttf_gain_over_ncfl_pct']:+.2f} "
            f"+- {b['ttf_gain_over_ncfl_pct_std']:.2f} %"
            if "ttf_gain_over_ncfl_pct" in b
            else ""
        )
        output(
            f"{key:>13}: TTF MAE {b['ttf_mae_s']:.2f} +- {b['ttf_mae_std_s']:.2f} s, "
            f"uptime MAE {b['uptime_mae_s']:.2f} +- {b['uptime_mae_std_s']:.2f} s{gain}"
        )
    logging.getLogger("tools.history").info(
        "wrote %s (%s s wall)", args.out / "results.json", res["wall_s"]
    )
    return 0


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    sys.exit(main())
