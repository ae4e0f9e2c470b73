"""The one labeller: time-to-failure and uptime labels of 1-s vectors (pure).

Every place that trains or scores a model labels its vectors here: the ALFA and mock-fleet
experiments (:func:`flight_labels` of a :class:`~companion.features.vectors.Flight`, through
``companion.predict.predictor.History.from_flight``) and the companion's own flights, live and
seeded (``companion.app.learning.labelled``, which calls :func:`label_rows` per flight).

Meaning of the labels (seconds)
-------------------------------
``ttf_s``
    Time to failure: seconds from the end of the vector's 1-s window to the soft-failure onset
    ``O``, ``max(O - t, 0)`` (0 once the failure has started).
``uptime_s``
    Uptime after failure, the paper's meaning: **seconds the drone keeps flying after the
    soft-failure onset**. Measured on a flown flight (``uptime="flown"``, ALFA) it is the flight
    time after ``max(t, O)`` up to the end ``D`` of the flight: ``D - max(t, O)`` (the whole
    post-failure flight time for a vector before the onset, what is left of it after the onset).
    When the flight after the onset is cut short by the mission (a companion lands its drone),
    the caller passes the uptime it knows instead (``uptime=<seconds>``: the companion's
    ``uptime_full_s``, how long a full battery lasts with the failure's measured consumption
    multiplier), the same for every vector of that flight.

Each value comes with a *kind*: ``LABEL_EXACT``, ``LABEL_LOWER`` (a lower bound) or
``LABEL_UNKNOWN``, so a censored flight is never given a made-up number. A flight without a
(seen) failure is right-censored: its time to failure is only known to be ``>= S - t`` (``S``:
how far the flight has been seen), its uptime is unknown. With the onset seen but not the end of
the flight, a flown uptime is a lower bound. Losses treat ``LOWER`` as a hinge (penalty only below
the bound) and ignore ``UNKNOWN``; errors are reported on ``EXACT`` labels only.

Examples
--------
>>> lab = label_rows(np.array([1.0, 5.0, 9.0]), seen_s=10.0, onset_s=6.0, ended=True)
>>> lab.ttf_s.tolist(), lab.uptime_s.tolist(), lab.uptime_kind.tolist()
([5.0, 1.0, 0.0], [4.0, 4.0, 1.0], [0, 0, 0])
>>> label_rows(np.array([1.0, 5.0]), seen_s=8.0).ttf_kind.tolist()  # no failure: lower bounds
[1, 1]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.features.vectors import Flight, FloatArray, IntArray

LABEL_EXACT = 0
LABEL_LOWER = 1
LABEL_UNKNOWN = 2


@dataclass(frozen=True, eq=False)
class Labels:
    """Per-vector labels: values in seconds and kinds (``LABEL_EXACT/LOWER/UNKNOWN``)."""

    ttf_s: FloatArray
    ttf_kind: IntArray
    uptime_s: FloatArray
    uptime_kind: IntArray


def label_rows(
    t_s: FloatArray,
    *,
    seen_s: float,
    onset_s: float | None = None,
    ended: bool = False,
    uptime: Literal["flown", "unknown"] | float = "flown",
) -> Labels:
    """Labels of vectors ending at ``t_s`` of one flight (see the module docstring).

    Parameters
    ----------
    t_s : array (n,)
        Window end times on the flight's clock.
    seen_s : float
        How far the flight has been seen (its end, for a finished flight).
    onset_s : float, optional
        Soft-failure onset on the same clock, if one has been seen; ``None``: no failure so far
        (right-censored time to failure).
    ended : bool
        ``seen_s`` is the end of the flight (a flown uptime is then exact, else a lower bound).
    uptime : "flown", "unknown" or float
        How the uptime after the onset is known: measured on the flight (``"flown"``), not at all
        (``"unknown"``), or given in seconds (exact, every vector).
    """
    t = np.asarray(t_s, dtype=np.float64)
    n = t.size
    up = np.zeros(n)
    up_kind = np.full(n, LABEL_UNKNOWN, dtype=np.int64)
    if onset_s is None:
        return Labels(
            np.maximum(seen_s - t, 0.0), np.full(n, LABEL_LOWER, dtype=np.int64), up, up_kind
        )
    ttf = np.maximum(onset_s - t, 0.0)
    if uptime == "flown":
        up = np.maximum(seen_s - np.maximum(t, onset_s), 0.0)
        up_kind[:] = LABEL_EXACT if ended else LABEL_LOWER
    elif uptime != "unknown":
        up = np.full(n, float(uptime))
        up_kind[:] = LABEL_EXACT
    return Labels(ttf, np.full(n, LABEL_EXACT, dtype=np.int64), up, up_kind)


def flight_labels(flight: Flight, reveal_s: float | None = None) -> Labels:
    """Time-to-failure and flown-uptime labels of every vector of ``flight``.

    Parameters
    ----------
    flight : Flight
    reveal_s : float, optional
        Only what is known at ``reveal_s`` seconds into the flight is used (default: the whole
        flight, i.e. ``duration_s``). Vectors after ``reveal_s`` still get labels computed from
        that knowledge; callers normally use only the revealed ones.
    """
    end = flight.duration_s
    known = end if reveal_s is None else min(float(reveal_s), end)
    onset = flight.onset_s
    seen_onset = onset if onset is not None and known >= onset else None
    return label_rows(flight.t_s, seen_s=known, onset_s=seen_onset, ended=known >= end)
