"""Simulated K-drone weighted continual federated learning (WCFL) against NCFL.

Set-up (the paper's section IV.A, made concrete)
------------------------------------------------
* ``K`` drones own disjoint training flights, non-IID by fault type: the flights are sorted by
  (fault, start time) and cut into ``K`` contiguous blocks (:func:`assign_drones`).
* Each drone's latest flight is its *current flight*; its earlier flights are its *old history*.
* The current flight is revealed node by node: at stage ``s = 0..nodes`` the first
  ``s / nodes`` of it is the *new history*, labelled only with what is known at that moment
  (before the failure has happened its time to failure is a lower bound, its uptime unknown;
  see :func:`companion.features.pipeline.flight_labels`).
* At every stage the leader runs ``rounds_per_stage`` FedAvg rounds
  (:class:`companion.fl.strategy.FedAvgStrategy`); each drone trains ``local_epochs`` on
  old + ``w`` x new history and the leader averages weighted by effective samples.
* WCFL: ``w >= 1`` and the global model carries over from node to node (continual).
  NCFL: the same rounds and epochs on the old history only (no new history, no weighting).
* The standardiser and target scaling are fitted on the drones' old history only (federated
  moments), the test flights are never used for anything but the evaluation after each round.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.features.pipeline import LABEL_EXACT, Flight
from companion.fl.strategy import FedAvgStrategy, FitResult
from companion.predict.predictor import (
    History,
    MeanBaseline,
    Predictor,
    concat,
    history_moments,
)

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class WcflConfig:
    """Simulation parameters; total epochs = (nodes + 1) x rounds_per_stage x local_epochs."""

    drones: int = 5
    nodes: int = 3
    rounds_per_stage: int = 15
    local_epochs: int = 50
    kind: str = "linear"
    seed: int = 0

    @property
    def total_epochs(self) -> int:
        """Global epochs one simulation runs."""
        return (self.nodes + 1) * self.rounds_per_stage * self.local_epochs


@dataclass
class SimResult:
    """One simulation: the test-loss curve, final test predictions and timing."""

    curve: list[tuple[int, float]]
    train_curve: list[tuple[int, float]]
    predictions: FloatArray
    local_round_cpu_s: list[float] = field(default_factory=list)
    rounds: int = 0
    skipped_clients: int = 0


def assign_drones(flights: Sequence[Flight], k: int) -> list[list[Flight]]:
    """Split flights into ``k`` disjoint, non-IID (by fault type) blocks, each chronological."""
    if k < 1:
        raise ValueError("need at least one drone")
    order = sorted(flights, key=lambda f: (f.fault, f.start_utc, f.name))
    blocks = [list(b) for b in np.array_split(np.array(order, dtype=object), k)]
    return [sorted(b, key=lambda f: (f.start_utc, f.name)) for b in blocks]


def test_loss(pred: FloatArray, h: History) -> float:
    """Mean of the time-to-failure and uptime MAE (s) over exact labels (the curves' loss)."""
    maes = []
    for j in range(2):
        ex = h.kind[:, j] == LABEL_EXACT
        if ex.any():
            maes.append(float(np.mean(np.abs(pred[ex, j] - h.y[ex, j]))))
    return float(np.mean(maes)) if maes else float("nan")


def simulate(
    train: Sequence[Flight],
    test: History,
    *,
    weight: float,
    continual: bool,
    cfg: WcflConfig,
) -> SimResult:
    """Run one WCFL (``continual=True``, new history x ``weight``) or NCFL simulation.

    Parameters
    ----------
    train : the training flights (split over ``cfg.drones`` drones).
    test : held-out history to evaluate on after every round.
    """
    blocks = [b for b in assign_drones(train, cfg.drones) if b]
    olds = [History.from_flights(b[:-1]) for b in blocks]
    currents = [b[-1] for b in blocks]
    stats_parts = [history_moments(h) for h in olds if h.n]
    if not stats_parts:  # every drone owns a single flight: fall back to the current flights
        stats_parts = [history_moments(History.from_flight(c, reveal_s=0.0)) for c in currents]
    global_model = Predictor.from_moments(cfg.kind, stats_parts, seed=cfg.seed)
    strategy = FedAvgStrategy(
        global_model.get_weights(),
        local_epochs=cfg.local_epochs,
        new_history_weight=weight if continual else 0.0,
    )
    locals_ = [global_model.clone() for _ in blocks]
    ids = [f"drone{i}" for i in range(len(blocks))]
    result = SimResult([], [], np.zeros((test.n, 2)))
    result.curve.append((0, test_loss(global_model.predict_history(test), test)))
    for stage in range(cfg.nodes + 1):
        news: list[History | None] = []
        for c in currents:
            if continual and stage > 0:
                news.append(History.from_flight(c, reveal_s=c.duration_s * stage / cfg.nodes))
            else:
                news.append(None)
        for _ in range(cfg.rounds_per_stage):
            instructions = strategy.configure_round(ids)
            results: list[FitResult] = []
            losses = []
            for ins, local, old, new in zip(instructions, locals_, olds, news, strict=True):
                n_eff = old.n + (ins.new_history_weight * new.n if new is not None else 0.0)
                if n_eff <= 0:
                    result.skipped_clients += 1
                    continue
                local.set_weights(ins.weights)
                tr = local.train(
                    old,
                    new,
                    ins.new_history_weight,
                    epochs=ins.epochs,
                    epoch_offset=ins.epoch_offset,
                    record_every=ins.epochs,
                )
                result.local_round_cpu_s.append(tr.cpu_s)
                last = tr.curve[-1][1] if tr.curve else float("nan")
                losses.append(last)
                results.append(
                    FitResult(ins.round_id, ins.client_id, local.get_weights(), tr.n_samples, last)
                )
            outcome = strategy.aggregate(results)
            result.rounds += 1
            global_model.set_weights(strategy.weights)
            pred = global_model.predict_history(test)
            result.curve.append((strategy.epochs_done, test_loss(pred, test)))
            result.train_curve.append((strategy.epochs_done, outcome.mean_loss))
    result.predictions = global_model.predict_history(test)
    return result


def central_training(
    train: Sequence[Flight], kind: str, *, epochs: int, seed: int = 0
) -> tuple[Predictor, float]:
    """Train one model on all training flights centrally; returns it and the CPU seconds."""
    h = concat([History.from_flights(train)])
    model = Predictor.create(kind, h, seed=seed)
    start = time.process_time()
    model.train(h, epochs=epochs, record_every=max(epochs, 1))
    return model, time.process_time() - start


def mean_baseline(train: Sequence[Flight]) -> MeanBaseline:
    """The training-mean predictor."""
    return MeanBaseline(History.from_flights(train))
