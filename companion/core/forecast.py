"""The one failure forecast, from the predictor to the composers (and the ground station).

A :class:`FailureForecast` says: drone ``drone_id`` will begin to fail softly ``ttf_s`` seconds
after ``made_at_vehicle_s`` and from then on consume ``multiplier`` times what the energy model
predicts for its speed and payload (the failure persists across recharges). It is made once, by
the predictor (:func:`companion.app.learning.forecast_latest` for the federated model,
:class:`companion.core.sim.ScenarioPredictor` offline), travels unchanged to the leader in the
status message, is gated by the prediction horizon and aged to the composition time in one place
(:meth:`FailureForecast.gated`, :meth:`FailureForecast.aged`), and the composers take it as it
is: a :class:`~companion.core.compose.base.Degradation` at ``now + ttf_s`` with ``multiplier``.

Fields
------
drone_id : int
    The drone (its MAVLink system id) the forecast is about.
ttf_s : float
    Seconds from ``made_at_vehicle_s`` to the soft-failure onset, >= 0 (0 = failing now).
multiplier : float
    Consumption multiplier from the onset on, >= 1 (1 = no extra consumption). The forecast
    carries the multiplier rather than an uptime so that nothing downstream converts it: an
    uptime ("seconds the drone keeps flying after the onset") depends on the battery at the
    onset and the speed, so it is derived from the forecast where it is shown
    (:func:`companion.core.severity.uptime_after_onset_s`), never carried.
made_at_vehicle_s : float
    When the forecast was made, in seconds on the clock of the one who ages it: the drone's
    vehicle time (autopilot boot seconds) live; mission seconds in the offline simulator and in
    the composers' calls (where the vehicle clock is the mission clock).

Examples
--------
>>> f = FailureForecast(drone_id=3, ttf_s=120.0, multiplier=1.6, made_at_vehicle_s=1000.0)
>>> f.onset_vehicle_s
1120.0
>>> f.aged(1050.0).ttf_s, f.aged(1200.0).ttf_s, f.aged(900.0).ttf_s
(70.0, 0.0, 120.0)
>>> f.gated(300.0) is f, f.gated(60.0), f.gated(0.0)
(True, None, None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class FailureForecast:
    """A predicted soft failure of one drone (see the module docstring for each field)."""

    drone_id: int
    ttf_s: float
    multiplier: float
    made_at_vehicle_s: float

    def __post_init__(self) -> None:
        if not self.ttf_s >= 0.0 or math.isinf(self.ttf_s):
            raise ValueError(f"time to failure must be finite and >= 0, got {self.ttf_s}")
        if not 1.0 <= self.multiplier < math.inf:
            raise ValueError(f"multiplier must be finite and >= 1, got {self.multiplier}")
        if not math.isfinite(self.made_at_vehicle_s):
            raise ValueError(f"made_at_vehicle_s must be finite, got {self.made_at_vehicle_s}")

    @property
    def onset_vehicle_s(self) -> float:
        """The predicted onset on the forecast's clock."""
        return self.made_at_vehicle_s + self.ttf_s

    def aged(self, vehicle_s: float) -> FailureForecast:
        """The same forecast as seen at ``vehicle_s``: time to failure counted from then (>= 0;
        a failure predicted earlier is in progress, 0). A time before ``made_at_vehicle_s``
        leaves the forecast unchanged (it is never made younger)."""
        if vehicle_s <= self.made_at_vehicle_s:
            return self
        return replace(
            self,
            ttf_s=max(0.0, self.ttf_s - (vehicle_s - self.made_at_vehicle_s)),
            made_at_vehicle_s=vehicle_s,
        )

    def gated(self, horizon_s: float) -> FailureForecast | None:
        """The forecast if it is acted upon with prediction horizon ``horizon_s``, else None.

        The gate looks at the time to failure *when the forecast was made*: a model that saw a
        precursor predicts a failure within the horizon; one beyond it means "no failure
        predicted" (a healthy drone's censored estimate must not count down into the horizon
        while it charges). ``horizon_s <= 0`` acts upon nothing. Gate first, then age.
        """
        if horizon_s <= 0.0 or self.ttf_s > horizon_s:
            return None
        return self
