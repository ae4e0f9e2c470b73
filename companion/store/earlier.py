"""Earlier flights (old history) written into a drone's history store (the SQLite edge).

An earlier flight arrives whole (flown offline, :mod:`sitl_mock.offline`, or imported): its 1-s
feature vectors, its energy samples and its soft-failure label go in as one transaction, so a
flight is either fully stored or absent. Rows have natural keys: writing a flight again adds
nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.features.vectors import FEATURES
from companion.store.history import EnergySample, FlightHistory


def finished_flights(store: FlightHistory) -> set[str]:
    """Ids of the flights of ``store`` that have ended (complete; a re-run skips them)."""
    return {fi.flight_id for fi in store.flights() if fi.ended_s is not None}


def write_earlier_flight(
    store: FlightHistory,
    flight_id: str,
    *,
    started_unix_s: float,
    duration_s: float,
    vectors: Sequence[tuple[float, Sequence[float]]],
    energy: Sequence[tuple[float, float, float, float]],
    payload_kg: float,
    onset_s: float | None,
    multiplier: float,
) -> None:
    """Store one earlier flight as flight ``flight_id``.

    Parameters
    ----------
    store : FlightHistory
        The drone's history.
    flight_id : str
        Flight id (``earlier-01``, ...).
    started_unix_s, duration_s : float
        When the flight started (Unix s) and how long it lasted.
    vectors : sequence of (t_s, values)
        1-s feature vectors (:data:`~companion.features.vectors.FEATURES` order), feature clock.
    energy : sequence of (t_s, battery_pct, power_w, speed_m_s)
        Energy samples, feature clock.
    payload_kg : float
        The payload flown.
    onset_s : float | None
        Soft-failure onset on the feature clock, None if the flight had none.
    multiplier : float
        The failure's consumption multiplier (the label's value).
    """
    with store.batch():
        store.begin_flight(flight_id, started_unix_s)
        for t_s, values in vectors:
            store.add_features(t_s, values, names=FEATURES)
        for t_s, pct, power, speed in energy:
            store.add_energy(
                EnergySample(t_s, pct, power_w=power, speed_m_s=speed, payload_kg=payload_kg)
            )
        if onset_s is not None:
            store.set_label(onset_s, "soft_failure", multiplier)
        store.end_flight(started_unix_s + duration_s)
