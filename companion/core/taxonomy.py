"""The paper's SDaaS failure taxonomy (section III.A) as plain functions.

Drone level: hard ``p - δ <= σ``, soft ``σ < p - δ <= α``. Swarm level: complete when any drone
fails hard or at least ``ω`` fail soft, partial otherwise when some fail soft. Delivery mission:
successful when all packages arrive within ``ρ`` of each other and inside ``<st, et>``.

Examples
--------
>>> classify_drone(performance=1.0, degradation=0.5, sigma=0.2, alpha=0.8)
<DroneFailure.SOFT: 'soft'>
>>> classify_swarm([DroneFailure.SOFT, DroneFailure.NONE], omega=2)
<SwarmFailure.PARTIAL: 'partial'>
>>> delivery_outcome([100.0, 130.0], window_start_s=50.0, window_end_s=200.0, rho_s=60.0).success
True
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


class DroneFailure(enum.Enum):
    """Drone-level failure class."""

    NONE = "none"
    SOFT = "soft"
    HARD = "hard"


class SwarmFailure(enum.Enum):
    """Swarm-level failure class."""

    NONE = "none"
    PARTIAL = "partial"
    COMPLETE = "complete"


def classify_drone(
    performance: float, degradation: float, sigma: float, alpha: float
) -> DroneFailure:
    """Classify one drone from its performance ``p`` and degradation ``δ >= 0``."""
    if degradation < 0.0:
        raise ValueError(f"degradation must be >= 0, got {degradation}")
    if not sigma < alpha:
        raise ValueError(
            f"the hard threshold σ={sigma} must lie below the soft threshold α={alpha}"
        )
    level = performance - degradation
    if level <= sigma:
        return DroneFailure.HARD
    if level <= alpha:
        return DroneFailure.SOFT
    return DroneFailure.NONE


def classify_swarm(failures: Iterable[DroneFailure], omega: int) -> SwarmFailure:
    """Complete if any hard failure or ``#soft >= ω``; partial if ``0 < #soft < ω``."""
    if omega < 1:
        raise ValueError(f"ω must be >= 1, got {omega}")
    fs = list(failures)
    hard = sum(f is DroneFailure.HARD for f in fs)
    soft = sum(f is DroneFailure.SOFT for f in fs)
    if hard >= 1 or soft >= omega:
        return SwarmFailure.COMPLETE
    if soft > 0:
        return SwarmFailure.PARTIAL
    return SwarmFailure.NONE


@dataclass(frozen=True)
class DeliveryOutcome:
    """Delivery-mission classification of the drones' arrival times."""

    early: bool
    late: bool
    non_simultaneous: bool

    @property
    def success(self) -> bool:
        """The paper's ``SD``: simultaneous and inside the window."""
        return not (self.early or self.late or self.non_simultaneous)

    @property
    def reasons(self) -> tuple[str, ...]:
        """Names of the broken conditions."""
        names = ("early", "late", "non_simultaneous")
        return tuple(
            n
            for n, flag in zip(names, (self.early, self.late, self.non_simultaneous), strict=True)
            if flag
        )


def delivery_outcome(
    arrival_times_s: Sequence[float], window_start_s: float, window_end_s: float, rho_s: float
) -> DeliveryOutcome:
    """Classify a delivery: early (any before ``st``), late (any after ``et``), non-simultaneous."""
    if not arrival_times_s:
        raise ValueError("no arrival times")
    first, last = min(arrival_times_s), max(arrival_times_s)
    return DeliveryOutcome(
        early=first < window_start_s,
        late=last > window_end_s,
        non_simultaneous=(last - first) > rho_s,
    )
