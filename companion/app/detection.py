"""The companion's online fault detection: its live telemetry through the detector (sans-IO).

:class:`DetectionWatch` takes every autopilot message with the vehicle time it arrived at,
turns it into a raw-rate :class:`~companion.features.samples.Sample` (the feature pipeline's
channel mapping) and feeds :class:`~companion.detect.core.OnlineDetector` while the drone
cruises, from ``CRUISE_SETTLE_S`` after entering cruise (the detector's "flight" is the
mission's cruise: its warm-up is the first cruise seconds; take-off, climbs, landings and the
ground are not fed). One detector per mission, so
a failure that begins between two legs is still compared against the drone's healthy cruise.

On the first alarm the core (:mod:`companion.app.core`) acts on the :class:`Detection`:

* the drone's forecast becomes "failing now": time to failure 0 from the alarm
  (:meth:`DetectionWatch.forecast`; the multiplier is the model's latest, at least
  ``1 + energy_epsilon``), in the statuses the leader's severities and the composers use;
* the energy watch looks now: :func:`hurry_energy_watch` lets it confirm from
  ``DETECTED_CONFIRM_SAMPLES`` consecutive cruise samples instead of its usual run, and the core
  takes an energy sample at once (the watch still measures the multiplier; a detection alone is
  never a confirmation);
* one log line, STATUSTEXT and the ground-station event ``FAULT_DETECTED`` (23).

Settings: the ``[detect]`` table of the swarm configuration (:class:`DetectSettings`).

**Which detector, by airframe.** The shipped model
(:data:`~companion.detect.shipped.SHIPPED_DETECTOR`) is learnt from the ALFA flights of a
fixed-wing airplane: its cross-flight levels mean nothing on a multirotor. So a configuration
whose detector carries a model runs it only on a vehicle whose HEARTBEAT says
``MAV_TYPE_FIXED_WING`` (1); on any other airframe, or before the first HEARTBEAT, the watch
runs the self-normalising per-flight CUSUM under it (:func:`~companion.detect.shipped.cusum_of`,
round 1's settings for the shipped model). The choice is made before the first sample is fed
and is in the report (``detector``).

Examples
--------
>>> from types import SimpleNamespace as NS
>>> w = DetectionWatch(DetectSettings(detector=DetectorConfig(
...     channels=("aspd_error_m_s",), warmup_s=5.0, k_z=2.0, h_z_s=1.0)))
>>> def nav(e): return NS(get_type=lambda: "NAV_CONTROLLER_OUTPUT", nav_roll=0.0, nav_pitch=0.0,
...                      alt_error=0.0, aspd_error=e, xtrack_error=0.0, wp_dist=10)
>>> [w.on_message(nav(10.0 * (-1) ** i), 0.5 * i, cruising=True) for i in range(50)].count(None)
50
>>> d = w.on_message(nav(400.0), 25.0, cruising=True)
>>> d is not None and d.channels
('aspd_error_m_s',)
>>> w.forecast(3, None, 1.2).ttf_s
0.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from companion.core.forecast import FailureForecast
from companion.detect.core import Detection, DetectorConfig, OnlineDetector
from companion.detect.shipped import SHIPPED_DETECTOR, cusum_of
from companion.features.samples import MessageSampler

CRUISE_SETTLE_S = 5.0
"""Seconds after entering cruise before the detector is fed (the acceleration to cruise speed
after a climb is a transition, not the drone's cruise)."""

MAV_TYPE_FIXED_WING = 1
"""HEARTBEAT ``type`` of the airframe the shipped model was learnt on (ALFA's Carbon-Z T-28)."""

DETECTED_CONFIRM_SAMPLES = 2
"""Consecutive over-consumption samples the energy watch needs after a detection (else its
``confirm_samples``, 4)."""


@dataclass(frozen=True)
class DetectSettings:
    """The ``[detect]`` table: ``enabled`` and the detector's settings (default: shipped)."""

    enabled: bool = True
    detector: DetectorConfig = field(default_factory=lambda: SHIPPED_DETECTOR)


class DetectionWatch:
    """Live telemetry -> samples -> the online detector, during cruise (sans-IO, no clock)."""

    def __init__(self, settings: DetectSettings | None = None) -> None:
        self.settings = settings if settings is not None else DetectSettings()
        self.sampler = MessageSampler()
        self.mav_type: int | None = None
        self.detector = OnlineDetector(self.for_airframe(None))
        self.fed = 0
        self._cruise_since: float | None = None

    def for_airframe(self, mav_type: int | None) -> DetectorConfig:
        """The detector settings for a vehicle of HEARTBEAT ``type`` ``mav_type`` (None:
        not known yet): the configured ones, but a learnt model only on a fixed wing.

        Examples
        --------
        >>> w = DetectionWatch()
        >>> w.for_airframe(MAV_TYPE_FIXED_WING) is SHIPPED_DETECTOR
        True
        >>> w.for_airframe(2).model is None  # a quadrotor: the per-flight CUSUM
        True
        """
        cfg = self.settings.detector
        if cfg.model is None or mav_type == MAV_TYPE_FIXED_WING:
            return cfg
        return cusum_of(cfg)

    @property
    def detection(self) -> Detection | None:
        """The (latched) detection of this mission, if any."""
        return self.detector.detection

    def on_message(self, msg: Any, vehicle_s: float, *, cruising: bool) -> Detection | None:
        """One autopilot message at vehicle time ``vehicle_s``; the detection when it fires."""
        if msg.get_type() == "HEARTBEAT" and self.fed == 0:
            mav_type = getattr(msg, "type", None)
            if isinstance(mav_type, int) and mav_type != self.mav_type:
                self.mav_type = mav_type  # (the choice is final once a sample is fed)
                self.detector = OnlineDetector(self.for_airframe(mav_type))
        if not cruising:
            self._cruise_since = None
            return None
        if self._cruise_since is None:
            self._cruise_since = vehicle_s
        settled = vehicle_s - self._cruise_since >= CRUISE_SETTLE_S
        if not self.settings.enabled or not settled or self.detector.detection is not None:
            return None
        sample = self.sampler.sample(msg, vehicle_s)
        if sample is None:
            return None
        self.fed += 1
        return self.detector.feed(sample, vehicle_s)

    def forecast(
        self, drone_id: int, model: FailureForecast | None, min_multiplier: float
    ) -> FailureForecast | None:
        """The forecast to report: "failing now" from the detection (``None``: no detection).

        The multiplier is the model's (``model``) if it has one, at least ``min_multiplier``
        (what the energy watch would need to confirm: ``1 + energy_epsilon``).
        """
        d = self.detector.detection
        if d is None:
            return None
        k = max(min_multiplier, model.multiplier if model is not None else 1.0)
        return FailureForecast(drone_id, 0.0, k, d.t_s)

    def report(self) -> dict[str, Any]:
        """For the delivery report: settings, what was fed, the detection."""
        d = self.detector.detection
        return {
            "enabled": self.settings.enabled,
            "detector": "model" if self.detector.cfg.model is not None else "cusum",
            "mav_type": self.mav_type,
            "samples_fed": self.fed,
            "dropped": self.sampler.stats.dropped_values + self.detector.stats.dropped,
            "score": self.detector.score,
            "detection": None
            if d is None
            else {
                "vehicle_s": d.t_s,
                "score": d.score,
                "channels": list(d.channels),
                "fault_hint": d.fault_hint,
            },
        }


def steady_cruise(cruise_stage: bool, view: Any, pilot: Any) -> bool:
    """The steady cruise the energy watch samples too: cruise stage, level (|climb| < 0.3 m/s),
    at the commanded speed (>= 5 m/s, within 1.5 m/s): no take-off, turn-in or arrival
    deceleration is fed to the detector (:class:`~companion.app.vehicle.EnergyWatch`'s gate).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> steady_cruise(True, NS(climb_m_s=0.1, groundspeed_m_s=10.0), NS(commanded_m_s=10.5))
    True
    >>> steady_cruise(True, NS(climb_m_s=0.1, groundspeed_m_s=6.0), NS(commanded_m_s=10.5))
    False
    """
    cmd = pilot.commanded_m_s
    speed = view.groundspeed_m_s
    if not cruise_stage or cmd is None or speed is None:
        return False
    return bool(abs(view.climb_m_s) < 0.3 and speed >= 5.0 and abs(speed - cmd) <= 1.5)


def hurry_energy_watch(watch: Any) -> None:
    """Make the energy watch confirm from fewer samples (a detection already points at it)."""
    watch.confirm_samples = max(1, min(int(watch.confirm_samples), DETECTED_CONFIRM_SAMPLES))


def detection_line(drone_id: int, d: Detection, when: str) -> str:
    """The one log line of a detection.

    Examples
    --------
    >>> detection_line(3, Detection(100.0, 7.5, ("aspd_error_m_s",), "engine"), "T+90 s")[:60]
    'drone 3: fault detected at T+90 s (score 7.5 z·s on aspd_err'
    """
    hint = f"; hint {d.fault_hint}" if d.fault_hint else ""
    chans = ", ".join(d.channels[:3])
    return (
        f"drone {drone_id}: fault detected at {when} (score {d.score:.1f} z·s on {chans}{hint}): "
        "time to failure 0"
    )


def act_on_detection(core: Any, d: Detection) -> None:
    """What the companion core does on a detection (see the module docstring): forecast
    "failing now", the energy watch hurried and sampled now, a log line, STATUSTEXT, event 23.

    ``core`` is the :class:`~companion.app.core.CompanionCore` (its ``watch``, ``forecast``,
    ``say``, ``_statustext``, ``_gcs_event``, ``_energy_sample`` and ``_clock`` helpers)."""
    from companion.mavlink.dialect import mavlink2
    from companion.mavlink.names import Event

    core.forecast = core.detected_forecast() or core.forecast
    hurry_energy_watch(core.watch)
    core.say(detection_line(core.drone_id, d, core._clock(d.t_s)))
    hint = f" {d.fault_hint}" if d.fault_hint else ""
    text = f"D{core.drone_id} fault detected{hint}: TTF 0"[:50]
    core._statustext(text, mavlink2.MAV_SEVERITY_WARNING)
    core._gcs_event(Event.FAULT_DETECTED)
    core._energy_sample()
