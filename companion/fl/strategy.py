"""A Flower-like FedAvg strategy for weighted continual federated learning (pure, no I/O).

The leader owns one :class:`FedAvgStrategy`. Per round it

1. calls :meth:`FedAvgStrategy.configure_round` with the ids of the reachable followers (and
   itself); each gets a :class:`FitInstruction` (global weights + how to train);
2. ships the instructions (``companion.fl.wire`` / ``round`` do the transport and timeouts);
   each client runs ``Predictor.set_weights(ins.weights)`` then
   ``Predictor.train(old, new, ins.new_history_weight, epochs=ins.epochs,
   epoch_offset=ins.epoch_offset)`` and answers a :class:`FitResult` whose ``num_samples`` is
   ``TrainResult.n_samples`` (old rows + weight x new rows);
3. calls :meth:`FedAvgStrategy.aggregate` with the results that arrived and the failures
   (timeouts, errors); the global weights become the sample-weighted average, or stay
   unchanged when fewer than ``min_fit_clients`` valid results came back.

NCFL (the paper's baseline) is the same strategy with ``new_history_weight = 0`` (new history
ignored) and no re-run at later nodes; WCFL uses ``w >= 1`` and runs again at every node.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.fl.aggregate import ClientUpdate, FloatArray, fedavg_round


@dataclass(frozen=True, eq=False)
class FitInstruction:
    """What one client must do in one round."""

    round_id: int
    client_id: str
    weights: list[FloatArray]
    epochs: int
    epoch_offset: int
    new_history_weight: float


@dataclass(frozen=True, eq=False)
class FitResult:
    """A client's answer: trained weights, effective sample count, final training loss."""

    round_id: int
    client_id: str
    weights: list[FloatArray]
    num_samples: float
    loss: float = float("nan")


@dataclass(frozen=True)
class FitFailure:
    """A client that did not answer usefully (timeout, exception, refused)."""

    client_id: str
    reason: str


@dataclass(frozen=True, eq=False)
class RoundOutcome:
    """What :meth:`FedAvgStrategy.aggregate` did in one round."""

    round_id: int
    aggregated: bool
    used: tuple[str, ...]
    missing: tuple[str, ...]
    rejected: dict[str, str] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    total_samples: float = 0.0
    mean_loss: float = float("nan")


class FedAvgStrategy:
    """Sample-weighted FedAvg over rounds; holds the global weights and the epoch counter.

    Parameters
    ----------
    initial_weights : plain arrays (``Predictor.get_weights()`` of the global model).
    local_epochs : epochs each client trains per round.
    new_history_weight : ``w`` of weighted continual learning (0 = ignore the new history).
    min_fit_clients : fewer valid results than this keep the previous global weights.
    """

    def __init__(
        self,
        initial_weights: Sequence[FloatArray],
        *,
        local_epochs: int,
        new_history_weight: float = 1.0,
        min_fit_clients: int = 1,
    ) -> None:
        if local_epochs <= 0:
            raise ValueError("local_epochs must be positive")
        if new_history_weight < 0:
            raise ValueError("new_history_weight must be >= 0")
        self.weights = [np.asarray(w, dtype=np.float64).copy() for w in initial_weights]
        self.local_epochs = int(local_epochs)
        self.new_history_weight = float(new_history_weight)
        self.min_fit_clients = int(min_fit_clients)
        self.round_id = 0
        self.epochs_done = 0
        self._pending: tuple[str, ...] = ()
        self.history: list[RoundOutcome] = []

    def configure_round(self, clients: Sequence[str]) -> list[FitInstruction]:
        """Start the next round for ``clients`` (distinct ids); returns one instruction each."""
        if len(set(clients)) != len(clients):
            raise ValueError("client ids must be distinct")
        self.round_id += 1
        self._pending = tuple(clients)
        return [
            FitInstruction(
                self.round_id,
                c,
                [w.copy() for w in self.weights],
                self.local_epochs,
                self.epochs_done,
                self.new_history_weight,
            )
            for c in clients
        ]

    def aggregate(
        self, results: Sequence[FitResult], failures: Sequence[FitFailure] = ()
    ) -> RoundOutcome:
        """Average the results of the current round into the global weights.

        Results for another round are rejected as stale; clients that neither answered nor
        failed are reported as missing. Never raises for bad client input.
        """
        stale = {
            r.client_id: f"stale round {r.round_id}" for r in results if r.round_id != self.round_id
        }
        current = [r for r in results if r.round_id == self.round_id]
        failed = {f.client_id: f.reason for f in failures}
        agg = fedavg_round(
            [ClientUpdate(r.client_id, r.weights, r.num_samples) for r in current],
            expected=[c for c in self._pending if c not in failed],
            reference=self.weights,
            min_clients=self.min_fit_clients,
        )
        rejected = {**stale, **agg.rejected}
        for cid in list(rejected):
            if cid in failed:
                rejected.pop(cid)
        losses = [r.loss for r in current if r.client_id in agg.used and np.isfinite(r.loss)]
        if agg.weights is not None:
            self.weights = agg.weights
            self.epochs_done += self.local_epochs
        outcome = RoundOutcome(
            self.round_id,
            agg.weights is not None,
            agg.used,
            agg.missing,
            rejected,
            failed,
            agg.total_samples,
            float(np.mean(losses)) if losses else float("nan"),
        )
        self.history.append(outcome)
        return outcome
