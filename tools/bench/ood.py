"""How far telemetry is from a predictor's training data (``Predictor.feature_distance_z``).

Prints, per set of telemetry, the distribution of the RMS z-score over sliding windows and the
share of windows above ``companion.mavlink.names.OOD_WARN_Z`` (and, for the replay, the share
the replay's domain check flags, which adds the not-flying test):

* ALFA held out: the real ALFA flights, 4-fold by flight; the z-score statistics are fitted on
  the other three folds only (distances need no trained weights), 10-vector windows (the replay's);
* the real tlogs (``small.tlog``: a disarmed ArduSub; ``tlog_data_0.tlog``) through the replay's
  ``--predict`` path with the shipped ALFA model;
* mock-domain flights (:mod:`sitl_mock.offline`'s ``sitl_mock`` flights of the demo fleet's
  seed, never trained on) with the mock model on the companion's 5-vector cruise windows, and with
  the shipped ALFA model.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tools._cli import ToolError

HELP = "distance of real, held-out and mock telemetry from the predictors' training data"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--data DIR] [--drones N] [--flights N]``."""
    parser.add_argument("--data", metavar="DIR", help="data folder (default ../shared/data)")
    parser.add_argument("--drones", type=int, default=5, help="mock drones (default 5)")
    parser.add_argument("--flights", type=int, default=3, help="mock flights each (default 3)")


def _windows(distance: Any, vectors: Sequence[Any], n: int) -> list[float]:
    return [distance(vectors[max(0, i - n + 1) : i + 1]) for i in range(len(vectors))]


SHARES_ABOVE = (3.0, 4.0, 5.0)
"""Thresholds whose exceedance shares are printed next to the configured one."""


def _row(name: str, d: Sequence[float], warn_z: float, flagged: float | None = None) -> None:
    import numpy as np

    a = np.asarray(d, dtype=np.float64)
    f = a[np.isfinite(a)]
    if not a.size:
        print(f"{name:52s} (no windows)")
        return
    q = np.percentile(f, [50, 95, 99]) if f.size else [np.nan] * 3
    flag = f"{flagged:6.1f} %" if flagged is not None else "      -"
    above = " ".join(f"{100 * np.mean(a > t):5.1f} %" for t in SHARES_ABOVE)
    print(
        f"{name:52s} {a.size:6d} {q[0]:6.2f} {q[1]:6.2f} {q[2]:6.2f} {np.max(a):7.2f}"
        f" {100 * np.mean(a > warn_z):6.1f} % {flag}  {above}"
    )


def run(args: argparse.Namespace) -> int:
    """Print the figures."""
    import numpy as np

    from companion.app.learning import CRUISE_MIN_SPEED_M_S, cruise_mask
    from companion.features.alfa import load_processed_folder
    from companion.features.standardise import Standardiser
    from companion.features.vectors import FeatureVector
    from companion.mavlink.names import OOD_WARN_Z
    from companion.paths import data_dir
    from companion.predict.predictor import Predictor, load_default_predictor
    from groundlink.predict import load_companion_predictor
    from groundlink.replay import ReplaySession, run_max

    if args.drones < 0 or args.flights < 0:
        raise ToolError("--drones and --flights must be >= 0")
    root = data_dir(args.data)
    alfa = root / "alfa" / "processed"
    if not (alfa / "flights.csv").is_file():
        raise ToolError(f"ALFA processed flights not found at {alfa} (pass --data DIR)")
    warn = float(OOD_WARN_Z)
    print(f"threshold OOD_WARN_Z = {warn:g} (RMS z-score over the measured features)")
    print(
        f"{'telemetry':52s} {'wins':>6s} {'p50':>6s} {'p95':>6s} {'p99':>6s} {'max':>7s}"
        f" {'> thr':>8s} {'flagged':>8s}  "
        + " ".join(f"{'> ' + format(t, 'g'):>7s}" for t in SHARES_ABOVE)
    )

    def vecs(f: Any) -> list[Any]:
        return [
            FeatureVector(float(t), tuple(float(v) for v in row), 1)
            for t, row in zip(f.t_s, f.x, strict=True)
        ]

    flights = load_processed_folder(alfa)
    order = np.random.default_rng(0).permutation(len(flights))
    folds = np.array_split(order, 4)
    held: list[float] = []
    slow = 0
    for fold in folds:
        test = set(int(i) for i in fold)
        train = np.vstack([flights[i].x for i in range(len(flights)) if i not in test])
        p = Predictor("mlp", Standardiser.fit(train), np.zeros(2), np.ones(2))
        for i in sorted(test):
            zs = _windows(p.feature_distance_z, vecs(flights[i]), 10)
            speed = np.hypot(flights[i].x[:, 0], flights[i].x[:, 1])
            slow += int(np.sum((speed < CRUISE_MIN_SPEED_M_S) & (np.asarray(zs) <= warn)))
            held += zs
    flagged = 100.0 * (slow + sum(z > warn for z in held)) / max(1, len(held))
    _row(f"ALFA held out ({len(flights)} flights, 4-fold)", held, warn, flagged)
    shipped = load_default_predictor()
    every = [z for f in flights for z in _windows(shipped.feature_distance_z, vecs(f), 10)]
    _row("ALFA, shipped model (its training data)", every, warn)

    for name in ("small.tlog", "tlog_data_0.tlog"):
        path = root / "tlogs" / name
        if not path.is_file():
            print(f"{name}: not found at {path}")
            continue
        session = ReplaySession(predictor=load_companion_predictor())
        run_max(session, path.read_bytes())
        zs = [p.ood_z if p.ood_z is not None else float("inf") for p in session.predictions]
        out = [p for p in session.predictions if p.in_domain is False]
        share = 100.0 * len(out) / max(1, len(session.predictions))
        _row(f"{name}, shipped model (replay --predict)", zs, warn, share)

    if args.drones and args.flights:
        from sitl_mock.offline import fly, plan_flights

        mock = Predictor.load(
            Path(__file__).resolve().parents[2] / "companion" / "data" / "predictor_mock.npz"
        )
        cruise: list[list[Any]] = []
        for d in range(1, args.drones + 1):
            for plan in plan_flights(d, 0.5, args.flights, 11, 240.0):
                rec = fly(plan)
                vs = [FeatureVector(t, vals, 1) for t, vals in rec.vectors]
                keep = cruise_mask(np.array([v.values for v in vs], dtype=np.float64))
                cruise.append([v for v, k in zip(vs, keep, strict=True) if k])
        n = args.drones * args.flights
        mz = [z for vs in cruise for z in _windows(mock.feature_distance_z, vs, 5)]
        _row(f"mock cruise ({n} flights), mock model", mz, warn)
        az = [z for vs in cruise for z in _windows(shipped.feature_distance_z, vs, 10)]
        _row(f"mock cruise ({n} flights), shipped ALFA model", az, warn)
    return 0
