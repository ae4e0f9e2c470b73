"""FedAvg: the sample-weighted average of client weights (pure, no I/O).

``fedavg(updates)`` returns ``sum_k n_k W_k / sum_k n_k`` layer by layer, where ``n_k`` is the
number of (effective) training samples of client ``k``: in weighted continual learning that is
``n_old + w * n_new``. Missing clients are simply absent from ``updates``; ``fedavg_round``
reports which expected clients were missing and which updates were rejected (and why) instead
of failing the round, as long as at least ``min_clients`` valid updates remain.

Examples
--------
>>> import numpy as np
>>> a = ClientUpdate("a", [np.array([0.0, 2.0])], 1.0)
>>> b = ClientUpdate("b", [np.array([4.0, 6.0])], 3.0)
>>> fedavg([a, b])[0].tolist()
[3.0, 5.0]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class AggregationError(ValueError):
    """No valid update to average, or updates that cannot be averaged together."""


@dataclass(frozen=True, eq=False)
class ClientUpdate:
    """One client's trained weights (plain arrays) and its sample count (> 0)."""

    client_id: str
    weights: Sequence[FloatArray]
    num_samples: float


def check_update(update: ClientUpdate, reference: Sequence[FloatArray] | None) -> str | None:
    """Why ``update`` cannot be averaged (against ``reference`` shapes), or ``None`` if valid."""
    n = update.num_samples
    if not isinstance(n, (int, float)) or not np.isfinite(n) or n <= 0:
        return f"num_samples must be a positive finite number, got {n!r}"
    if reference is not None:
        if len(update.weights) != len(reference):
            return f"{len(update.weights)} weight arrays, expected {len(reference)}"
        for i, (w, r) in enumerate(zip(update.weights, reference, strict=True)):
            if np.shape(w) != np.shape(r):
                return f"layer {i} has shape {np.shape(w)}, expected {np.shape(r)}"
    for i, w in enumerate(update.weights):
        if not np.all(np.isfinite(np.asarray(w, dtype=np.float64))):
            return f"layer {i} contains NaN or infinity"
    return None


def fedavg(updates: Sequence[ClientUpdate]) -> list[FloatArray]:
    """Sample-weighted average of the updates' weights.

    Raises
    ------
    AggregationError
        ``updates`` is empty or any update is invalid (see :func:`check_update`).
    """
    if not updates:
        raise AggregationError("no client updates to aggregate")
    ref = [np.asarray(w, dtype=np.float64) for w in updates[0].weights]
    for u in updates:
        reason = check_update(u, ref)
        if reason is not None:
            raise AggregationError(f"client {u.client_id}: {reason}")
    total = float(sum(u.num_samples for u in updates))
    out = [np.zeros_like(r) for r in ref]
    for u in updates:
        share = float(u.num_samples) / total
        for acc, w in zip(out, u.weights, strict=True):
            acc += share * np.asarray(w, dtype=np.float64)
    return out


@dataclass(frozen=True, eq=False)
class RoundAggregate:
    """Result of :func:`fedavg_round`.

    Attributes
    ----------
    weights : list of arrays or None
        The averaged weights, ``None`` if fewer than ``min_clients`` valid updates arrived.
    used : tuple of str
        Clients whose updates were averaged.
    missing : tuple of str
        Expected clients that sent nothing.
    rejected : dict
        Client id -> reason, for updates that were dropped (bad shape, NaN, duplicate, unknown).
    total_samples : float
        Sum of the used clients' sample counts.
    """

    weights: list[FloatArray] | None
    used: tuple[str, ...]
    missing: tuple[str, ...]
    rejected: dict[str, str] = field(default_factory=dict)
    total_samples: float = 0.0


def fedavg_round(
    updates: Iterable[ClientUpdate],
    *,
    expected: Sequence[str] | None = None,
    reference: Sequence[FloatArray] | None = None,
    min_clients: int = 1,
) -> RoundAggregate:
    """Average the valid updates of one round; never raises for bad or missing clients.

    Parameters
    ----------
    updates : ClientUpdate objects (any order).
    expected : client ids the round was sent to; others are rejected as ``unknown client``.
    reference : the global weights the clients started from (shape check); default: the first
        valid update's shapes.
    min_clients : fewer valid updates than this -> ``weights is None``.
    """
    rejected: dict[str, str] = {}
    valid: list[ClientUpdate] = []
    seen: set[str] = set()
    ref = None if reference is None else [np.asarray(r, dtype=np.float64) for r in reference]
    expected_set = None if expected is None else set(expected)
    for u in updates:
        if expected_set is not None and u.client_id not in expected_set:
            rejected[u.client_id] = "unknown client"
            continue
        if u.client_id in seen:
            rejected[u.client_id] = "duplicate update"
            continue
        reason = check_update(u, ref)
        if reason is not None:
            rejected[u.client_id] = reason
            continue
        if ref is None:
            ref = [np.asarray(w, dtype=np.float64) for w in u.weights]
        seen.add(u.client_id)
        valid.append(u)
    missing = tuple(c for c in (expected or ()) if c not in seen and c not in rejected)
    used = tuple(u.client_id for u in valid)
    if len(valid) < max(1, min_clients):
        return RoundAggregate(None, used, missing, rejected, 0.0)
    return RoundAggregate(
        fedavg(valid), used, missing, rejected, float(sum(u.num_samples for u in valid))
    )
