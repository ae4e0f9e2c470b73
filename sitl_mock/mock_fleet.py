"""The mock domain's learning experiments on offline fleets (an edge: worker processes, files).

:func:`train_model` trains the shipped mock-domain initial model
(``companion/data/predictor_mock.npz``) on the seeded earlier flights of a *separate* fleet
(``TRAIN_SEED``), so the demo drones' own old history is never in it. Deterministic (one torch
thread, fixed seed, full batch): byte-identical output. :func:`mock_fleet` flies a fleet's old
history and held-out current flights, :func:`wcfl_mock` runs WCFL against NCFL on such fleets.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from companion.features.vectors import Flight
from companion.procpool import process_pool
from sitl_mock.offline import (
    DEFAULT_FLIGHT_S,
    DEFAULT_SEED,
    PRECURSOR_S,
    TRAIN_SEED,
    EarlierFlight,
    fly,
    plan_flights,
)
from sitl_mock.seed import SeedError, load_seeded, seed_folder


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
        raise SeedError("no training vectors were produced")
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


def as_flights(flights: list[EarlierFlight], name: str) -> list[Flight]:
    """Fly ``flights`` and return them as :class:`~companion.features.vectors.Flight` objects
    (``t_s`` since take-off, features outside the mock model's inputs switched off)."""
    import numpy as np

    from companion.app.learning import model_inputs_only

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
) -> tuple[list[Flight], list[Flight]]:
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
        done = [as_flights(fl, name) for fl, name in work]
    else:
        with process_pool(jobs) as ex:
            done = list(ex.map(as_flights, *zip(*work, strict=True)))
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
    say: Callable[[str], None] | None = None,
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

    keys = {"ncfl": None, "w0": 0.0, **{f"w{fmt_w(w)}": float(w) for w in weights}}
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


def fmt_w(w: float) -> str:
    return str(int(w)) if float(w).is_integer() else str(w)
