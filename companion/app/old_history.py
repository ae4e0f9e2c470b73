"""Earlier flights from the durable history, labelled for training (the old history)."""

from __future__ import annotations

import math

import numpy as np

from companion.app.learning import FlightLabel, labelled
from companion.core.energy import DroneProfile
from companion.features.vectors import FEATURES
from companion.predict.predictor import History
from companion.store.history import FlightHistory

__all__ = ["MAX_OLD_ROWS", "old_history"]

MAX_OLD_ROWS = 5000
"""At most this many (the newest) old-history rows train a model (bounds the training time)."""


def old_history(store: FlightHistory, profile: DroneProfile, payload_kg: float) -> History:
    """Earlier flights' cruise vectors from the store, labelled (:func:`learning.labelled`):
    time to the flight's recorded soft failure (exact) and the uptime of a full battery with its
    multiplier, else a lower bound (the flight ended without one)."""
    table = store.old_history(FEATURES)
    if len(table) == 0:
        return History.empty()
    known: dict[str, FlightLabel] = {}
    for lab in store.labels("old", kind="soft_failure"):
        if lab.flight_id not in known:
            known[lab.flight_id] = FlightLabel(math.inf, lab.t_s, lab.value)
    rows = np.asarray(table.flight_id)
    flights = {}
    for f in set(table.flight_id):
        end = float(table.t_s[rows == f].max())
        k = known.get(f)
        flights[f] = (
            FlightLabel(end, None, None) if k is None else FlightLabel(end, k.onset_s, k.multiplier)
        )
    h = labelled(table.x, table.t_s, table.flight_id, flights, profile, payload_kg)
    keep = slice(max(0, h.n - MAX_OLD_ROWS), h.n)  # bound the training time
    return History(h.x[keep], h.t_s[keep], h.segment[keep], h.y[keep], h.kind[keep])
