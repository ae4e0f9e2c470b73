"""Drone- and swarm-level failure severity (the paper's section IV.B).

Energy is tracked as *percentage of a full battery consumed*. For one drone on one segment:

* ``DEC`` (default energy consumption) comes from the energy model at the drone's speed and
  payload: ``DEC(t) = DEC_0 + rate·t``, where ``DEC_0 = 100 - battery at the segment start``;
* ``AEC`` (actual energy consumption) follows ``DEC`` until the predicted failure time ``FT`` and
  then the forecast's consumption multiplier ``k`` times the default rate (the paper states it
  as the rate implied by the predicted uptime, ``rate_after = (100 - AEC_FT) / uptime``;
  :func:`implied_multiplier` is that conversion, :func:`uptime_after_onset_s` its inverse);
* ``DLS = 1 - (DEC_node - DEC_FT) / (AEC_node - AEC_FT)`` and the hard threshold
  ``σ = 1 - DEC_node / 100``; ``DLS > σ`` means the drone is predicted to fail hard;
* ``SLS`` is the mean DLS over the soft- and hard-failing drones; low / mid / high by thirds.

Examples
--------
The paper's worked example (DEC at the failure time 20 %, at the next node 80 %):

>>> round(dls(dec_node_pct=80, dec_ft_pct=20, aec_node_pct=120, aec_ft_pct=20), 6)
0.4
>>> round(hard_threshold(80), 6)
0.2
>>> severity_level(0.5)
<SeverityLevel.MID: 'mid'>
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.energy import DroneProfile, power_w
from companion.core.taxonomy import DroneFailure


class SeverityLevel(enum.Enum):
    """Thirds of the [0, 1] severity scale."""

    LOW = "low"
    MID = "mid"
    HIGH = "high"


def severity_level(score: float) -> SeverityLevel:
    """Low below 1/3, mid below 2/3, high from 2/3 on."""
    if score < 1.0 / 3.0:
        return SeverityLevel.LOW
    if score < 2.0 / 3.0:
        return SeverityLevel.MID
    return SeverityLevel.HIGH


def consumption_pct_per_s(profile: DroneProfile, speed_m_s: float, payload_kg: float) -> float:
    """Default consumption in % of a full battery per second at this speed and payload."""
    return 100.0 * power_w(profile, speed_m_s, payload_kg) / profile.battery_capacity_j


def dls(dec_node_pct: float, dec_ft_pct: float, aec_node_pct: float, aec_ft_pct: float) -> float:
    """Drone-level severity ``1 - (DEC_node - DEC_FT) / (AEC_node - AEC_FT)``, in [0, 1]."""
    actual = aec_node_pct - aec_ft_pct
    default = dec_node_pct - dec_ft_pct
    if actual <= 0.0 or default <= 0.0:
        return 0.0
    return min(1.0, max(0.0, 1.0 - default / actual))


def hard_threshold(dec_node_pct: float) -> float:
    """``σ = 1 - DEC_node / 100``: the battery share left at the next node with no failure."""
    return 1.0 - dec_node_pct / 100.0


@dataclass(frozen=True)
class DroneSeverity:
    """Severity of one drone on one segment."""

    drone_id: int
    dls: float
    sigma: float
    failure_in_segment: bool
    failure_after_s: float | None
    multiplier: float

    @property
    def failure(self) -> DroneFailure:
        """Hard if ``DLS > σ``, soft if failing on the segment, else none."""
        if not self.failure_in_segment:
            return DroneFailure.NONE
        return DroneFailure.HARD if self.dls > self.sigma else DroneFailure.SOFT


def implied_multiplier(battery_at_failure_pct: float, uptime_s: float, rate_pct_s: float) -> float:
    """Consumption multiplier implied by flying ``uptime_s`` on what is left at the failure."""
    if rate_pct_s <= 0.0 or uptime_s <= 0.0:
        return 1.0
    return max(1.0, (battery_at_failure_pct / uptime_s) / rate_pct_s)


def drone_severity(
    drone_id: int,
    profile: DroneProfile,
    payload_kg: float,
    speed_m_s: float,
    segment_m: float,
    battery_start_pct: float,
    failure_after_s: float | None,
    multiplier: float,
) -> DroneSeverity:
    """Severity of one drone flying one segment, from its forecast failure.

    ``failure_after_s``: seconds from the segment start to the predicted onset (``None``: no
    failure predicted; a failure already in progress begins at 0); ``multiplier``: the
    forecast's consumption multiplier after the onset
    (:class:`companion.core.forecast.FailureForecast`).
    """
    rate = consumption_pct_per_s(profile, speed_m_s, payload_kg)
    t_node = segment_m / speed_m_s
    dec0 = 100.0 - battery_start_pct
    dec_node = dec0 + rate * t_node
    sigma = hard_threshold(dec_node)
    if failure_after_s is None or failure_after_s >= t_node:
        return DroneSeverity(drone_id, 0.0, sigma, False, None, 1.0)
    ft = max(0.0, failure_after_s)
    dec_ft = dec0 + rate * ft
    k = max(1.0, multiplier)
    aec_node = dec_ft + k * rate * (t_node - ft)
    return DroneSeverity(drone_id, dls(dec_node, dec_ft, aec_node, dec_ft), sigma, True, ft, k)


def uptime_after_onset_s(
    profile: DroneProfile, payload_kg: float, battery_pct: float, ttf_s: float, multiplier: float
) -> float:
    """Seconds the drone keeps flying after a forecast onset (for display: the ground station's
    ``UPTIME``): at base speed from ``battery_pct`` now, what is left at the onset ``ttf_s``
    from now (a full battery when the onset lies beyond the current charge: the drone will
    have recharged by then), consumed ``multiplier`` times faster."""
    rate = consumption_pct_per_s(profile, profile.base_speed_m_s, payload_kg)
    left = battery_pct - rate * ttf_s
    if left <= 0.0:
        left = 100.0
    return left / (max(1.0, multiplier) * rate)


def sls(severities: Sequence[DroneSeverity]) -> float:
    """Swarm-level severity: mean DLS over the drones failing on the segment (0 if none)."""
    failing = [s.dls for s in severities if s.failure is not DroneFailure.NONE]
    return sum(failing) / len(failing) if failing else 0.0
