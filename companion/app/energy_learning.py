"""Learning this vehicle's power curve in flight, keeping it with the history, planning with it.

:class:`EnergyLearningMixin` is mixed into :class:`~companion.app.core.CompanionCore` (sans-IO):

* **learn**: every SYS_STATUS sample (battery consumed = 100 - battery_remaining %, armed and
  off the ground, ground speed, climb rate, payload) goes into an
  :class:`~companion.core.energy_fit.EnergyFitter` against the *uncorrected* energy model with
  this vehicle's pack (``profile_within(swarm.profile, own envelope)``). Learning stops for the
  rest of the flight once a soft failure is confirmed (its extra draw is not the airframe's);
* **keep**: each flight's sufficient statistics are stored in the history's metadata table
  under ``energy_fit:<flight id>`` whenever an interval closes; at start the other flights'
  (the old history: earlier flights) are read back, and this flight's when the companion
  restarts mid-flight. A malformed entry is dropped with one log line, never raised;
* **plan**: with the *earlier flights'* estimate (:func:`~companion.core.energy_fit.estimate`
  of the stored statistics): it goes in this drone's :class:`~companion.app.protocol.Status`
  (``energy_fit``); its own profile (forecasts, severities) and its energy watch (soft-failure
  confirmation) are the model corrected by it when the correction counts
  (:func:`~companion.core.energy_fit.planning_fit`). The leader plans with
  :func:`~companion.core.energy_fit.swarm_fit` of the members' estimates
  (:mod:`companion.app.core_envelope`), rebuilding its composer when it moves by more than
  :data:`REPLAN_REL`; every later composition (the next leg, a re-composition) uses it. This
  flight's data is reported live (``energy_fit`` in the report, ``PWR_K_NOW`` to the ground
  station) and planned with from the next flight on: within a flight an extra draw is the
  paper's soft failure (:class:`~companion.app.vehicle.EnergyWatch`), not the airframe — an
  in-flight re-plan with it absorbed a 1.6 × failure in the live test
  (``tests/companion/test_app_live.py``) before the watch confirmed it. When a failure is
  confirmed, the intervals after its onset are dropped and learning stops for the flight.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from companion.app.vehicle import EnergyWatch, VehicleView
from companion.config import DroneConfig
from companion.core.energy import DroneProfile
from companion.core.energy_fit import (
    UNKNOWN_FIT,
    EnergyFit,
    EnergyFitter,
    FitStats,
    apply_fit,
    estimate,
    fit_to_dict,
    planning_fit,
    swarm_fit,
)
from companion.core.envelope import Envelope, profile_within
from companion.store.history import FlightHistory

__all__ = ["META_PREFIX", "REPLAN_REL", "EnergyLearningMixin", "fit_moved", "read_old_stats"]

META_PREFIX = "energy_fit:"
"""History metadata key of one flight's statistics: ``energy_fit:<flight id>``."""
REPLAN_REL = 0.02
"""The leader rebuilds its composer when a planning factor moved by more than 2 %."""


def fit_moved(old: EnergyFit | None, new: EnergyFit) -> bool:
    """Whether ``new`` differs from what was planned with (``old``) enough to re-plan.

    Examples
    --------
    >>> a = EnergyFit("scale", 0.42, 0.42, 0.01, 0.01, 40, 400.0, 150.0, 63.0)
    >>> b = EnergyFit("scale", 0.425, 0.425, 0.01, 0.01, 41, 410.0, 151.0, 64.0)
    >>> fit_moved(None, a), fit_moved(a, b), fit_moved(a, UNKNOWN_FIT)
    (True, False, True)
    """
    if old is None or old.known != new.known:
        return True
    return any(
        abs(n / o - 1.0) > REPLAN_REL
        for o, n in ((old.hover_scale, new.hover_scale), (old.speed_scale, new.speed_scale))
    )


def read_old_stats(
    store: FlightHistory, flight_id: str
) -> tuple[FitStats, FitStats | None, list[str]]:
    """The statistics of the other flights in ``store`` (summed), this flight's (``None``: none
    stored) and one log line per malformed entry (dropped)."""
    old, mine, lines = FitStats(), None, []
    for fi in store.flights():
        text = store.meta(META_PREFIX + fi.flight_id)
        if text is None:
            continue
        try:
            stats = FitStats.from_dict(json.loads(text))
        except ValueError as exc:  # json.JSONDecodeError is a ValueError
            lines.append(
                f"energy fit of flight {fi.flight_id} in the history is malformed, dropped: {exc}"
            )
            continue
        if fi.flight_id == flight_id:
            mine = stats
        else:
            old = old + stats
    return old, mine, lines


class EnergyLearningMixin:
    """The energy-learning part of :class:`~companion.app.core.CompanionCore` (see the module)."""

    # provided by CompanionCore / EnvelopeMixin
    drone_id: int
    flight_id: str
    me: DroneConfig
    view: VehicleView
    watch: EnergyWatch
    history: FlightHistory | None
    profile: DroneProfile
    base_profile: DroneProfile
    say: Callable[[str], None]

    def _init_energy(self) -> None:
        self.energy = EnergyFitter()
        self.energy_old = FitStats()
        """The earlier flights' statistics (from the history)."""
        self._energy_restored = False
        self._energy_frozen = False
        self._energy_applied: EnergyFit | None = None
        self.energy_log: list[str] = []

    @property
    def _model_profile(self) -> DroneProfile:
        """The uncorrected model with this vehicle's envelope (its pack, its speed band)."""
        env: Envelope | None = getattr(self, "vlimits").envelope  # noqa: B009 (EnvelopeMixin)
        return self.base_profile if env is None else profile_within(self.base_profile, env)

    def _energy_say(self, line: str) -> None:
        self.energy_log.append(line)
        self.say(f"drone {self.drone_id}: {line}")

    def _energy_restore(self) -> None:
        """Read the earlier flights' statistics (and this flight's) once a history is there."""
        if self._energy_restored or self.history is None:
            return
        self._energy_restored = True
        old, mine, lines = read_old_stats(self.history, self.flight_id)
        for line in lines:
            self._energy_say(line)
        self.energy_old = old
        if mine is not None:
            self.energy = EnergyFitter(stats=mine)
        if old.n or mine is not None:
            self._energy_say(
                f"energy model from earlier flights: {estimate(old).describe()}"
                + ("" if mine is None else f"; this flight so far {mine.n} intervals")
            )
        self._energy_profiles()

    @property
    def energy_fit(self) -> EnergyFit:
        """This vehicle's estimate so far: the earlier flights and this one (reported)."""
        return estimate(self.energy_old + self.energy.stats)

    @property
    def energy_fit_planned_own(self) -> EnergyFit:
        """The estimate this drone plans with: the earlier flights'."""
        return estimate(self.energy_old)

    def _learn_energy(self) -> None:
        """One SYS_STATUS sample (called from the core's energy sample)."""
        self._energy_restore()
        v = self.view
        c = self.watch.confirmed
        if c is not None and not self._energy_frozen:
            self._energy_frozen = True
            dropped = self.energy.truncate_after(c.onset_vehicle_s)
            self._energy_say(
                "energy learning stopped for this flight: soft failure confirmed; "
                f"{dropped} intervals after its onset dropped"
            )
            self._save_energy()
        if self._energy_frozen or v.vehicle_s is None or v.battery_pct is None:
            return
        if v.battery_pct < 0.0:
            return  # the vehicle does not report its remaining battery
        closed = self.energy.sample(
            self._model_profile,
            v.vehicle_s,
            100.0 - v.battery_pct,
            v.armed and not v.on_ground,
            v.groundspeed_m_s,
            v.climb_m_s,
            self.me.payload_kg,
        )
        if closed:
            self._save_energy()

    def _save_energy(self) -> None:
        """This flight's statistics into the history (a failure is said once, never raised)."""
        if self.history is None:
            return
        try:
            self.history.set_meta(
                META_PREFIX + self.flight_id, json.dumps(self.energy.stats.to_dict())
            )
        except Exception as exc:  # a full disk never stops the flight
            if not any("not saved" in ln for ln in self.energy_log):
                self._energy_say(f"energy fit not saved to the history: {exc}")

    def _energy_profiles(self, *, again: bool = False) -> None:
        """Own profile and watch corrected by the earlier flights' estimate (``again``: the
        model changed, e.g. the envelope was read: apply even if unmoved)."""
        model = self._model_profile
        fit = planning_fit(self.energy_fit_planned_own)
        self.watch.profile = apply_fit(model, fit)
        if not again and not fit_moved(self._energy_applied, fit):
            return
        first = self._energy_applied is None
        self._energy_applied = fit
        self.profile = apply_fit(model, fit)
        line = f"own energy model: {fit.describe()}"
        if (fit.known or not first) and line not in self.energy_log[-1:]:
            self._energy_say(line)

    def energy_status(self) -> EnergyFit | None:
        """The estimate for this drone's status: the earlier flights' (``None``: none)."""
        self._energy_restore()
        fit = self.energy_fit_planned_own
        return fit if fit.intervals or fit.known else None

    def swarm_energy_fit(self, statuses: dict[int, Any], members: list[int]) -> EnergyFit:
        """What the leader plans with: the hungriest member's estimate that counts (a member
        without one, or without a status, counts as the model as written)."""
        fits = []
        for d in members:
            s = statuses.get(d)
            fit = None if s is None else getattr(s, "energy_fit", None)
            fits.append(UNKNOWN_FIT if fit is None else planning_fit(fit))
        return swarm_fit(fits)

    def planned_fit_dict(self) -> dict[str, Any] | None:
        """The correction the leader's composer uses now (``None``: not built with one yet)."""
        planned: EnergyFit | None = getattr(self, "planned_fit", None)
        return None if planned is None else fit_to_dict(planned)

    def energy_report(self) -> dict[str, Any]:
        """The report's energy part: the estimate, the earlier flights', the one this drone's
        profile uses, the one the leader planned with (``None`` if not the leader), the log."""
        planned: EnergyFit | None = getattr(self, "planned_fit", None)
        return {
            "energy_fit": fit_to_dict(self.energy_fit),
            "energy_fit_earlier": fit_to_dict(estimate(self.energy_old)),
            "energy_fit_own": None
            if self._energy_applied is None
            else fit_to_dict(self._energy_applied),
            "energy_fit_planned": None if planned is None else fit_to_dict(planned),
            "energy_fit_bad_samples": self.energy.bad_samples,
            "energy_log": list(self.energy_log),
        }
