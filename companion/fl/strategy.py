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

The live swarm's leader (:class:`companion.fl.round.RoundNode`) uses the same class: it passes
the live nodes to :meth:`FedAvgStrategy.configure_round` (with the swarm's round number and its
current global model), and closes each round with :meth:`FedAvgStrategy.aggregate`, which also
applies the quorum (:meth:`FedAvgStrategy.quorum`: ``min_fit_clients``, and with
``quorum_fraction`` a fraction of the clients the round was sent to).

NCFL (the paper's baseline) is the same strategy with ``new_history_weight = 0`` (new history
ignored) and no re-run at later nodes; WCFL uses ``w >= 1`` and runs again at every node.
"""

from __future__ import annotations

import math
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
    quorum_fraction : also at least this fraction of the round's clients (0 = off, the offline
        experiments; the live swarm uses ``RoundConfig.quorum_fraction``).

    Examples
    --------
    >>> s = FedAvgStrategy([np.zeros(2)], local_epochs=1, quorum_fraction=0.5)
    >>> [i.client_id for i in s.configure_round(["1", "2", "3"])], s.quorum(3)
    (['1', '2', '3'], 2)
    >>> out = s.aggregate([FitResult(1, "1", [np.ones(2)], 1.0)])
    >>> out.aggregated, out.missing
    (False, ('2', '3'))
    """

    def __init__(
        self,
        initial_weights: Sequence[FloatArray],
        *,
        local_epochs: int,
        new_history_weight: float = 1.0,
        min_fit_clients: int = 1,
        quorum_fraction: float = 0.0,
    ) -> None:
        if local_epochs <= 0:
            raise ValueError("local_epochs must be positive")
        if new_history_weight < 0:
            raise ValueError("new_history_weight must be >= 0")
        if not 0.0 <= quorum_fraction <= 1.0:
            raise ValueError("quorum_fraction must be in [0, 1]")
        self.weights = [np.asarray(w, dtype=np.float64).copy() for w in initial_weights]
        self.local_epochs = int(local_epochs)
        self.new_history_weight = float(new_history_weight)
        self.min_fit_clients = int(min_fit_clients)
        self.quorum_fraction = float(quorum_fraction)
        self.round_id = 0
        self.epochs_done = 0
        self._pending: tuple[str, ...] = ()
        self.history: list[RoundOutcome] = []

    def select_clients(self, available: Sequence[str]) -> list[str]:
        """The clients of the next round among ``available``: every one of them, as in the
        paper (every drone of the mission trains); raises ``ValueError`` on repeated ids."""
        if len(set(available)) != len(available):
            raise ValueError("client ids must be distinct")
        return list(available)

    def quorum(self, n_clients: int) -> int:
        """Valid results a round sent to ``n_clients`` clients needs to be aggregated."""
        return max(1, self.min_fit_clients, math.ceil(self.quorum_fraction * n_clients))

    def configure_round(
        self,
        clients: Sequence[str],
        *,
        round_id: int | None = None,
        weights: Sequence[FloatArray] | None = None,
    ) -> list[FitInstruction]:
        """Start the next round for the selected ``clients``; returns one instruction each.

        ``round_id`` numbers the round (default: the previous one + 1; the live swarm passes
        its own round numbers); ``weights`` replaces the global model first (a node that has
        just become the leader starts from the model it holds).
        """
        picked = self.select_clients(clients)
        self.round_id = self.round_id + 1 if round_id is None else int(round_id)
        if weights is not None:
            self.weights = [np.asarray(w, dtype=np.float64).copy() for w in weights]
        self._pending = tuple(picked)
        return [
            FitInstruction(
                self.round_id,
                c,
                [w.copy() for w in self.weights],
                self.local_epochs,
                self.epochs_done,
                self.new_history_weight,
            )
            for c in picked
        ]

    def admit(self, client_id: str) -> None:
        """Count ``client_id`` as a client of the current round (an answer from a node the
        round was not sent to, e.g. one that joined the swarm meanwhile)."""
        if client_id not in self._pending:
            self._pending = (*self._pending, client_id)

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
            min_clients=self.quorum(len(self._pending)),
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
