"""A day's stream of delivery orders: the experiments' requests with arrival times.

Orders arrive as a Poisson process (exponential gaps at ``rate_per_h``, seeded) or, without a
rate, evenly spread over the day. Each order is one request of
:func:`~companion.core.requests.generate_requests` (same endpoints, packages and window), whose
window counts from the order's arrival: a swarm dispatched later has less of it left.

Examples
--------
>>> arrival_times_s(3, 86400.0, None, seed=1)
(0.0, 28800.0, 57600.0)
>>> ts = arrival_times_s(1000, 86400.0, 60.0, seed=1)
>>> len(ts), all(a <= b for a, b in zip(ts, ts[1:]))
(1000, True)
>>> parse_arrivals("poisson:70.8"), parse_arrivals("even")
(70.8, None)
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from companion.core.model import Request

DAY_S = 86400.0


@dataclass(frozen=True)
class Order:
    """A request placed at day time ``arrival_s`` (its window counts from then)."""

    request: Request
    arrival_s: float


def arrival_times_s(n: int, day_s: float, rate_per_h: float | None, seed: int) -> tuple[float, ...]:
    """``n`` non-decreasing arrival times: Poisson at ``rate_per_h`` (may run past ``day_s``)
    or, with ``None``, ``day_s / n`` apart from 0."""
    if n < 0:
        raise ValueError(f"the number of orders must be >= 0, got {n}")
    if rate_per_h is None:
        return tuple(i * day_s / max(n, 1) for i in range(n))
    if not rate_per_h > 0.0:
        raise ValueError(f"the arrival rate must be > 0 per hour, got {rate_per_h}")
    rng = random.Random(f"arrivals:{seed}")
    t = 0.0
    out = []
    for _ in range(n):
        t += rng.expovariate(rate_per_h / 3600.0)
        out.append(t)
    return tuple(out)


def parse_arrivals(text: str) -> float | None:
    """``poisson:RATE`` (orders per hour) -> RATE; ``even`` -> ``None``; ``ValueError`` else."""
    if text == "even":
        return None
    kind, _, rate = text.partition(":")
    try:
        value = float(rate)
    except ValueError:
        value = float("nan")
    if kind != "poisson" or not value > 0.0:
        raise ValueError(
            f"--arrivals must be 'even' or 'poisson:RATE' (per hour > 0), got {text!r}"
        )
    return value
