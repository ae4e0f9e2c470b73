"""Simulated K-drone weighted continual federated learning (WCFL) against NCFL.

Set-up (the paper's section IV.A, made concrete)
------------------------------------------------
* ``K`` drones own disjoint training flights, non-IID by fault type: the flights are sorted by
  (fault, start time) and cut into ``K`` contiguous blocks (:func:`assign_drones`). These are
  the drones' *old history*.
* **NCFL** (one shot on old history): the leader runs FedAvg rounds
  (:class:`companion.fl.strategy.FedAvgStrategy`) on the old history only, ``pretrain_rounds``
  x ``local_epochs`` epochs on the paper's stepped learning rate (:func:`pretrain`). Its model
  predicts the whole of every held-out flight.
* **WCFL**: the held-out flights are the drones' *current missions* (:func:`mission_plan`,
  flown ``K`` at a time, one per drone). A mission has ``nodes`` legs; after each leg the drone
  is at a node and what it flew so far is its *new history*, labelled only with what is known
  at that moment (:func:`new_history`; a flight that has not failed yet has a time to failure
  that is a lower bound and an unknown uptime, see
  :func:`companion.features.labels.flight_labels`). Two ways to cut missions out of the
  held-out flights (``WcflConfig.protocol``):

  - ``"legs"`` (the live companion's case): a mission is ``nodes`` consecutive held-out
    sorties in start-time order, one per leg, the drone landing (and charging) at a node
    after each; the new history at node ``s`` is the ``s`` sorties already flown, complete.
  - ``"within"``: a mission is one held-out flight cut into ``nodes`` equal-time parts (the
    new history at node ``s`` is its first ``s / nodes``), as if it had landed mid-flight.

  At every node the drones retrain ``node_rounds`` FedAvg rounds on old + ``w`` x new history
  (FedAvg weights each drone by its effective samples ``n_old + w n_new``), continuing from
  the previous node's model (continual), and the new global model predicts the next leg
  (:func:`simulate_wcfl`).
* **What is scored** (:func:`scored_mask`): the rows of every leg after the first, each
  predicted by the model of the node before it and before those rows are revealed. Before
  node 1 no new history exists and WCFL is NCFL, so the first legs are left out of both.
  The exact labels used for scoring come from the whole flight, never from training.
* Learning rate of the continual step: the pre-training ends on the schedule's last step
  (1e-4), where a few hundred Adam epochs move a z-scored linear weight by at most ~0.03, i.e.
  the new history could not change the model. Each node's retraining therefore runs at the
  schedule's middle step, 1e-3 (``node_epoch_offset`` = 1000 global epochs), a fine-tuning rate
  fixed a priori (not chosen on the test flights).
* The standardiser and target scaling are fitted on the drones' old history only (federated
  moments); the held-out flights enter training only through their revealed part, at the node
  where a real drone would have flown it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.features.labels import LABEL_EXACT
from companion.features.vectors import Flight
from companion.fl.strategy import FedAvgStrategy, FitResult
from companion.predict.model import LR_STEP_EPOCHS
from companion.predict.predictor import (
    History,
    MeanBaseline,
    Predictor,
    concat,
    history_moments,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class WcflConfig:
    """Simulation parameters.

    ``pretrain_rounds`` x ``local_epochs`` epochs of FedAvg on the old history (NCFL), then
    ``node_rounds`` x ``local_epochs`` epochs at each of the nodes ``1..nodes-1`` (WCFL), on
    the learning-rate step that global epoch ``node_epoch_offset`` has.
    """

    drones: int = 5
    nodes: int = 3
    pretrain_rounds: int = 60
    node_rounds: int = 5
    local_epochs: int = 50
    node_epoch_offset: int = LR_STEP_EPOCHS
    kind: str = "linear"
    seed: int = 0
    protocol: str = "within"
    """``"within"``: a current flight is one held-out flight, its thirds are the legs between
    nodes; ``"legs"``: a current mission is ``nodes`` consecutive held-out flights (sorties),
    one leg each, the drone landing at a node after every leg (:func:`mission_plan`)."""
    new_history: str = "all"
    """``"all"``: every revealed row, censored ones as lower bounds (what a drone knows);
    ``"exact"``: only the revealed rows with an exact time to failure (a diagnostic)."""

    @property
    def pretrain_epochs(self) -> int:
        """Global epochs of the NCFL (old-history) training."""
        return self.pretrain_rounds * self.local_epochs

    @property
    def node_epochs(self) -> int:
        """Epochs of the continual retraining at one node."""
        return self.node_rounds * self.local_epochs


@dataclass
class SimResult:
    """One simulation over a set of held-out flights.

    ``predictions`` (rows of ``History.from_flights(test_flights)``) are the online predictions;
    ``scored`` marks the rows after node 1 (the ones the WCFL/NCFL comparison uses).
    """

    curve: list[tuple[int, float]]
    train_curve: list[tuple[int, float]]
    predictions: FloatArray
    scored: BoolArray
    local_predictions: FloatArray | None = None
    local_round_cpu_s: list[float] = field(default_factory=list)
    rounds: int = 0
    skipped_clients: int = 0


@dataclass
class Pretrained:
    """The NCFL model and what WCFL continues from."""

    model: Predictor
    olds: list[History]
    curve: list[tuple[int, float]]
    train_curve: list[tuple[int, float]]
    local_round_cpu_s: list[float]


def assign_drones(flights: Sequence[Flight], k: int) -> list[list[Flight]]:
    """Split flights into ``k`` disjoint, non-IID (by fault type) blocks, each chronological."""
    if k < 1:
        raise ValueError("need at least one drone")
    order = sorted(flights, key=lambda f: (f.fault, f.start_utc, f.name))
    blocks = [list(b) for b in np.array_split(np.array(order, dtype=object), k)]
    return [sorted(b, key=lambda f: (f.start_utc, f.name)) for b in blocks]


def missions(test_flights: Sequence[Flight], k: int) -> list[list[Flight]]:
    """Held-out flights as current flights: ``k`` at a time (drone ``i`` flies the ``i``-th),
    in name order, so the pairing uses no label."""
    order = sorted(test_flights, key=lambda f: f.name)
    return [order[i : i + k] for i in range(0, len(order), k)]


def reveal_times(flight: Flight, nodes: int) -> list[float]:
    """Seconds into ``flight`` at which nodes ``0..nodes`` are reached (0, D/nodes, ..., D)."""
    return [flight.duration_s * s / nodes for s in range(nodes + 1)]


@dataclass(frozen=True)
class Leg:
    """One leg of a drone's current mission, flown between two nodes.

    The leg's rows are those of ``flight`` after ``after_s`` (``-inf``: the whole flight); once
    it is flown, ``flight`` is known up to ``until_s`` (``None``: the flight has ended, so its
    labels are complete).
    """

    flight: Flight
    after_s: float
    until_s: float | None


def _within_legs(flight: Flight, nodes: int) -> list[Leg]:
    """``flight`` cut into ``nodes`` equal-time legs (the ``"within"`` protocol)."""
    t = reveal_times(flight, nodes)
    return [
        Leg(flight, t[s] if s else -np.inf, t[s + 1] if s + 1 < nodes else None)
        for s in range(nodes)
    ]


def mission_plan(
    test_flights: Sequence[Flight], k: int, nodes: int, protocol: str = "within"
) -> list[list[list[Leg]]]:
    """Held-out flights as current missions: batches of up to ``k`` missions flown together
    (drone ``i`` flies the ``i``-th), each a list of legs. No label is used.

    ``"within"``: every held-out flight (in name order) is one mission whose ``nodes`` legs are
    its equal-time parts (node ``s`` reached at ``s / nodes`` of its duration). ``"legs"``:
    each aircraft's held-out flights (``Flight.aircraft``; ALFA has one) in start-time order,
    cut into missions of ``nodes`` consecutive sorties, each sortie one leg ending with a
    landing at a node (a last, shorter mission takes the rest); missions in aircraft order.

    Examples
    --------
    >>> from companion.features.vectors import Flight
    >>> fl = [Flight(f"f{i}", "engine", np.arange(1.0, 5.0), np.zeros((4, 22)), 4.0, 3.0,
    ...              start_utc=f"2018-07-18 10:0{i}") for i in range(4)]
    >>> [[len(m) for m in b] for b in mission_plan(fl, 5, 3, "legs")]
    [[3, 1]]
    >>> [[len(m) for m in b] for b in mission_plan(fl, 2, 3, "within")]
    [[3, 3], [3, 3]]
    """
    if protocol == "within":
        return [[_within_legs(f, nodes) for f in batch] for batch in missions(test_flights, k)]
    if protocol != "legs":
        raise ValueError(f"unknown protocol {protocol!r} (within or legs)")
    flown: list[list[Leg]] = []
    for craft in sorted({f.aircraft for f in test_flights}):
        order = sorted(
            (f for f in test_flights if f.aircraft == craft), key=lambda f: (f.start_utc, f.name)
        )
        flown += [
            [Leg(f, -np.inf, None) for f in order[i : i + nodes]]
            for i in range(0, len(order), nodes)
        ]
    return [flown[i : i + k] for i in range(0, len(flown), k)]


def scored_mask(test_flights: Sequence[Flight], nodes: int, protocol: str = "within") -> BoolArray:
    """Rows of ``History.from_flights(test_flights)`` that the comparison scores: those of the
    legs after the first (before node 1 no new history exists and WCFL is NCFL)."""
    masks = {f.name: np.zeros(f.t_s.size, dtype=bool) for f in test_flights}
    for batch in mission_plan(test_flights, 1, nodes, protocol):
        for mission in batch:
            for leg in mission[1:]:
                masks[leg.flight.name] |= leg.flight.t_s > leg.after_s
    return np.concatenate([masks[f.name] for f in test_flights])


def scored_history(test_flights: Sequence[Flight], nodes: int, protocol: str = "within") -> History:
    """The scored rows of the held-out flights (for :func:`pretrain`'s loss curve)."""
    test = History.from_flights(test_flights)
    return _subset(test, scored_mask(test_flights, nodes, protocol))


def new_history(legs: Sequence[Leg]) -> History:
    """What a drone knows of its mission after flying ``legs``: each flight up to the end of
    its last flown leg, labelled as known then (``flight_labels`` in the feature pipeline)."""
    known: dict[str, Leg] = {}
    for leg in legs:
        known[leg.flight.name] = leg
    return concat([History.from_flight(leg.flight, reveal_s=leg.until_s) for leg in known.values()])


def test_loss(pred: FloatArray, h: History) -> float:
    """Mean of the time-to-failure and uptime MAE (s) over exact labels (the curves' loss)."""
    maes = []
    for j in range(2):
        ex = h.kind[:, j] == LABEL_EXACT
        if ex.any():
            maes.append(float(np.mean(np.abs(pred[ex, j] - h.y[ex, j]))))
    return float(np.mean(maes)) if maes else float("nan")


def _subset(h: History, rows: BoolArray) -> History:
    return History(h.x[rows], h.t_s[rows], h.segment[rows], h.y[rows], h.kind[rows])


def _round(
    strategy: FedAvgStrategy,
    locals_: Sequence[Predictor],
    olds: Sequence[History],
    news: Sequence[History | None],
    *,
    epoch_offset: int | None,
    cpu: list[float],
) -> tuple[float, int]:
    """One FedAvg round; returns the mean local loss and the number of skipped clients."""
    ids = [f"drone{i}" for i in range(len(locals_))]
    instructions = strategy.configure_round(ids)
    results: list[FitResult] = []
    skipped = 0
    for ins, local, old, new in zip(instructions, locals_, olds, news, strict=True):
        n_eff = old.n + (ins.new_history_weight * new.n if new is not None else 0.0)
        if n_eff <= 0:
            skipped += 1
            continue
        local.set_weights(ins.weights)
        tr = local.train(
            old,
            new,
            ins.new_history_weight,
            epochs=ins.epochs,
            epoch_offset=ins.epoch_offset if epoch_offset is None else epoch_offset,
            record_every=ins.epochs,
        )
        cpu.append(tr.cpu_s)
        last = tr.curve[-1][1] if tr.curve else float("nan")
        results.append(
            FitResult(ins.round_id, ins.client_id, local.get_weights(), tr.n_samples, last)
        )
    outcome = strategy.aggregate(results)
    return outcome.mean_loss, skipped


def pretrain(train: Sequence[Flight], cfg: WcflConfig, test: History | None = None) -> Pretrained:
    """NCFL: FedAvg over the drones' old history (all training flights), one shot.

    ``test`` (optional) is only evaluated after every round, for the loss curve.
    """
    blocks = [b for b in assign_drones(train, cfg.drones) if b]
    olds = [History.from_flights(b) for b in blocks]
    model = Predictor.from_moments(cfg.kind, [history_moments(h) for h in olds], seed=cfg.seed)
    strategy = FedAvgStrategy(
        model.get_weights(), local_epochs=cfg.local_epochs, new_history_weight=0.0
    )
    locals_ = [model.clone() for _ in blocks]
    out = Pretrained(model, olds, [], [], [])
    if test is not None:
        out.curve.append((0, test_loss(model.predict_history(test), test)))
    for _ in range(cfg.pretrain_rounds):
        loss, _ = _round(
            strategy,
            locals_,
            olds,
            [None] * len(olds),
            epoch_offset=None,
            cpu=out.local_round_cpu_s,
        )
        model.set_weights(strategy.weights)
        out.train_curve.append((strategy.epochs_done, loss))
        if test is not None:
            out.curve.append((strategy.epochs_done, test_loss(model.predict_history(test), test)))
    return out


def ncfl_result(pre: Pretrained, test_flights: Sequence[Flight], cfg: WcflConfig) -> SimResult:
    """NCFL's predictions of the held-out flights (the pre-trained model, all rows)."""
    test = History.from_flights(test_flights)
    scored = scored_mask(test_flights, cfg.nodes, cfg.protocol)
    pred = pre.model.predict_history(test)
    curve = list(pre.curve)  # on the scored rows if pretrain() was given scored_history()
    last = test_loss(pred[scored], _subset(test, scored))
    end = cfg.pretrain_epochs
    curve += [(end + s * cfg.node_epochs, last) for s in range(1, cfg.nodes)]
    return SimResult(curve, list(pre.train_curve), pred, scored, pred.copy())


def simulate_wcfl(
    pre: Pretrained,
    test_flights: Sequence[Flight],
    *,
    weight: float,
    cfg: WcflConfig,
    recency: bool = False,
) -> SimResult:
    """WCFL over the held-out flights as current missions (see the module docstring).

    Parameters
    ----------
    pre : the NCFL pre-training (shared by all weights, so only the continual step differs).
    test_flights : held-out flights, flown as current missions (:func:`mission_plan`), up to
        ``cfg.drones`` at a time.
    weight : ``w``, how many times a row of new history counts (sample weight).
    recency : only the most recently flown leg counts ``w`` times; the mission's earlier legs
        join the old history (weight 1) -- recency weighting (issue 15; ``"legs"`` only).
    """
    test = History.from_flights(test_flights)
    scored = scored_mask(test_flights, cfg.nodes, cfg.protocol)
    scored_h = _subset(test, scored)
    pred = pre.model.predict_history(test)
    local_pred = pred.copy()
    res = SimResult(list(pre.curve), list(pre.train_curve), pred, scored, local_pred)
    starts = np.cumsum([0] + [f.t_s.size for f in test_flights])
    index = {f.name: i for i, f in enumerate(test_flights)}
    k = len(pre.olds)
    plan = mission_plan(test_flights, k, cfg.nodes, cfg.protocol)
    strategies = [
        FedAvgStrategy(
            pre.model.get_weights(), local_epochs=cfg.local_epochs, new_history_weight=weight
        )
        for _ in plan
    ]
    locals_ = [[pre.model.clone() for _ in range(k)] for _ in plan]
    glob = pre.model.clone()
    for s in range(1, cfg.nodes):
        for batch, strategy, locs in zip(plan, strategies, locals_, strict=True):
            news: list[History | None] = [None] * k
            olds = list(pre.olds)
            recent = recency and cfg.protocol == "legs"
            for d, mission in enumerate(batch):
                new = new_history(mission[s - 1 : s] if recent else mission[:s])
                if recent and s > 1:
                    olds[d] = concat([pre.olds[d], new_history(mission[: s - 1])])
                if cfg.new_history == "exact":
                    new = _subset(new, new.kind[:, 0] == LABEL_EXACT)
                news[d] = new
            for r in range(cfg.node_rounds):
                offset = cfg.node_epoch_offset + ((s - 1) * cfg.node_rounds + r) * cfg.local_epochs
                loss, skipped = _round(
                    strategy, locs, olds, news, epoch_offset=offset, cpu=res.local_round_cpu_s
                )
                res.train_curve.append((cfg.pretrain_epochs + s * cfg.node_epochs, loss))
                res.skipped_clients += skipped
                res.rounds += 1
            glob.set_weights(strategy.weights)
            for d, mission in enumerate(batch):
                if s >= len(mission):
                    continue  # this drone's mission has ended
                leg = mission[s]
                f = leg.flight
                i = index[f.name]
                later = f.t_s > leg.after_s  # this leg and after: not revealed yet
                rows = np.arange(int(starts[i]), int(starts[i + 1]))[later]
                part = History.from_flight(f)
                pred[rows] = glob.predict_history(part)[later]
                local_pred[rows] = locs[d].predict_history(part)[later]
        # loss of the online predictions if no later node retrained (final after the last)
        res.curve.append(
            (cfg.pretrain_epochs + s * cfg.node_epochs, test_loss(pred[scored], scored_h))
        )
    return res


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
