"""Flight-level detection scores: the definitions of docs/detection.md (after Keipour et al.).

Per flight, with ``alarm`` the detector's first (latched) alarm and ``onset`` the injected
fault's first non-zero failure status:

* failure flight, ``onset <= alarm <= onset + horizon_s``: a true positive, delay
  ``alarm - onset``;
* any alarm before the onset, or any alarm in a no-failure flight: a false positive (a failure
  flight alarmed early is *also* a miss: the detector latched on the wrong moment);
* failure flight without a (timely) alarm: a false negative; no-failure flight without alarm: a
  true negative.

precision = TP / (TP + FP), recall = TP / failure flights, accuracy = (TP + TN) / flights —
the counts behind Keipour, Mousaei & Scherer (ICRA 2019): 15 TP, 2 FP, 4 TN of 22 flights give
their 88.23 % precision and recall and 86.36 % accuracy.

Examples
--------
>>> s = score_alarms([(None, 3.0), (10.0, 11.0), (10.0, 5.0), (None, None)], horizon_s=60.0)
>>> s.tp, s.fp, s.fn, s.tn, s.precision, s.recall
(1, 2, 1, 1, 0.3333333333333333, 0.5)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

HORIZON_S = math.inf
"""Default: an alarm any time after the onset (until the flight ends) counts as a detection."""


@dataclass(frozen=True)
class AlarmScores:
    """Counts and rates of :func:`score_alarms` (delays in seconds, NaN when no TP)."""

    tp: int
    fp: int
    fn: int
    tn: int
    precision: float
    recall: float
    accuracy: float
    f1: float
    delay_mean_s: float
    delay_p90_s: float
    delay_max_s: float
    n_flights: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN -> None)."""
        return {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in asdict(self).items()
        }


def _p90(xs: Sequence[float]) -> float:
    if not xs:
        return math.nan
    s = sorted(xs)
    pos = 0.9 * (len(s) - 1)
    lo, hi = math.floor(pos), math.ceil(pos)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def score_alarms(
    pairs: Sequence[tuple[float | None, float | None]], *, horizon_s: float = HORIZON_S
) -> AlarmScores:
    """Score ``(onset_s or None, alarm_s or None)`` per flight (the module's definitions)."""
    tp = fp = fn = tn = 0
    delays: list[float] = []
    for onset, alarm in pairs:
        if onset is None:
            if alarm is None:
                tn += 1
            else:
                fp += 1
            continue
        if alarm is not None and alarm < onset:
            fp += 1
            fn += 1
        elif alarm is not None and alarm - onset <= horizon_s:
            tp += 1
            delays.append(alarm - onset)
        else:
            fn += 1
    n = len(pairs)
    prec = tp / (tp + fp) if tp + fp else math.nan
    n_fail = sum(1 for o, _ in pairs if o is not None)
    rec = tp / n_fail if n_fail else math.nan
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else math.nan
    return AlarmScores(
        tp,
        fp,
        fn,
        tn,
        prec,
        rec,
        (tp + tn) / n if n else math.nan,
        f1,
        sum(delays) / len(delays) if delays else math.nan,
        _p90(delays),
        max(delays) if delays else math.nan,
        n,
    )
