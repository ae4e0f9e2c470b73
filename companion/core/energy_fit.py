"""A vehicle's power curve learned from its measured consumption (pure): :class:`EnergyFitter`.

The energy model (:mod:`companion.core.energy`, Stolaroff et al. 2018) predicts the power of an
airframe from its mass, drag and efficiency; no autopilot parameter gives those, so on a real
vehicle the model can be far off (docs/real_sitl.md: the ``paper`` airframe's model expected
147-177 % of the battery for a leg that used 67 % on ArduCopter SITL). This module fits a
per-vehicle correction from what the companion sees in flight.

Data
----
Each telemetry sample gives the time, the battery *consumed* so far in % of the pack (``100 -
battery_remaining``: the one figure every autopilot reports; finer counters such as consumed mAh
divided by the capacity work the same) and the flight state: airborne or not, ground speed,
climb rate and payload. Between two samples the model's power at the earlier sample's state is
split in two parts (:func:`power_parts_w`):

* ``H`` — hover power plus the climb work ``m g v_up / η`` while climbing (the mock's battery
  drain exactly, :mod:`sitl_mock.vehicle`), and
* ``S`` — the speed-dependent part ``P(V) - P(hover)``,

integrated to energies (J); on the ground the model draws nothing. The measured side is the
consumed % times the pack energy (the plan's % is of the same ``battery_capacity_j``).

Intervals
---------
Samples are grouped into *intervals* that end when the measured consumption has grown by at
least ``step_pct`` since the interval began. With a battery that reports whole percents
(ArduPilot's ``battery_remaining``) an interval therefore runs from one change of the reading to
the next, so its measured consumption is one exact quantum and the quantisation does not bias
the fit; the part before the first change is dropped. A reading that goes *down* by
``step_pct`` or more (charging, a pack swap, a reboot) restarts the alignment; a smaller drop is
taken as noise. An interval whose measured/predicted ratio is outside ``[RATIO_MIN, RATIO_MAX]``
(a pack swap not seen, a counter reset) is dropped and counted.

Fits (weighted least squares, weight ``1 / x`` for an interval predicted to use ``x`` J: the
error of a counted consumption grows with it)
------------------------------------------------------------------------------------------
* ``scale``: one factor ``k`` with ``y ≈ k (H + S)``, i.e. ``k = Σy / Σx`` (the ratio of the
  totals), standard error ``σ / √Σx`` from the weighted residuals;
* ``hover+speed``: ``y ≈ k_h H + k_s S``, solved from the 2×2 normal equations.

Rule (fixed before any SITL or mock figure was looked at): the two-factor fit is used only if
there are at least :data:`MIN_INTERVALS_TWO` intervals, the two parts are not nearly collinear
over them (weighted correlation below :data:`MAX_COLLINEARITY`: one speed flown throughout
never separates them), both factors are positive, and its BIC is lower than the one-factor
fit's by more than :data:`BIC_MARGIN` (2: "positive evidence", Kass & Raftery 1995, "Bayes
Factors", JASA 90:773, section 3.2). Otherwise one factor. With too little data (fewer than
:data:`MIN_INTERVALS` intervals or under :data:`MIN_PREDICTED_PCT` % of the pack predicted) the
estimate is *unknown*: factor 1, ``known`` False.

The sums are sufficient statistics (:class:`FitStats`): flights combine by adding them, and they
persist as plain numbers.

Examples
--------
A vehicle that draws 60 % of what the model says, reporting whole percents:

>>> from companion.core.energy import PHANTOM3_PROFILE as P
>>> f = EnergyFitter()
>>> pct_per_s = 0.6 * power_w(P, 5.0, 0.0) / P.battery_capacity_j * 100.0
>>> for t in range(0, 400):
...     _ = f.sample(P, float(t), float(int(pct_per_s * t)), True, 5.0, 0.0, 0.0)
>>> fit = estimate(f.stats)
>>> fit.model, round(fit.hover_scale, 2), fit.known
('scale', 0.6, True)
>>> estimate(FitStats()).hover_scale, estimate(FitStats()).known
(1.0, False)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from companion.core.energy import G_M_S2, HOVER_SPEED_M_S, DroneProfile, power_w

__all__ = [
    "BIC_MARGIN",
    "MAX_COLLINEARITY",
    "MIN_INTERVALS",
    "MIN_INTERVALS_TWO",
    "MIN_PREDICTED_PCT",
    "EnergyFit",
    "EnergyFitter",
    "FitStats",
    "apply_fit",
    "estimate",
    "fit_from_dict",
    "fit_to_dict",
    "planning_fit",
    "power_parts_w",
    "swarm_fit",
]

MIN_INTERVALS = 3
"""Fewer closed intervals than this: the estimate is unknown (factor 1)."""
MIN_PREDICTED_PCT = 5.0
"""Less than this share of the pack predicted over the intervals: unknown (factor 1)."""
MIN_INTERVALS_TWO = 10
"""The two-factor fit needs at least this many intervals."""
MAX_COLLINEARITY = 0.98
"""The two-factor fit needs the weighted correlation of H and S below this."""
BIC_MARGIN = 2.0
"""The two-factor fit must lower the BIC by more than this (Kass & Raftery 1995)."""
MIN_EFFECT = 0.05
"""A correction is planned with only if a factor differs from 1 by more than this and by more
than :data:`SIGNIFICANT_SD` standard errors (:func:`planning_fit`)."""
SIGNIFICANT_SD = 2.0
"""See :data:`MIN_EFFECT`."""
RATIO_MIN, RATIO_MAX = 0.1, 10.0
"""An interval measured outside [0.1, 10] × its prediction is dropped (not the vehicle's draw)."""


def power_parts_w(
    profile: DroneProfile, speed_m_s: float, climb_m_s: float, payload_kg: float
) -> tuple[float, float]:
    """The model's power in flight as (hover + climb work, speed-dependent part), in W.

    ``speed_m_s`` below the hover airspeed is hover; ``climb_m_s > 0`` adds the climb work
    ``m g v_up / η`` (descending regenerates nothing). The sum is the mock vehicle's draw.

    Examples
    --------
    >>> from companion.core.energy import PHANTOM3_PROFILE as P
    >>> h, s = power_parts_w(P, 0.0, 0.0, 0.0)
    >>> s, round(h, 1) == round(power_w(P, 0.1, 0.0), 1)
    (0.0, True)
    >>> h2, _ = power_parts_w(P, 0.0, 2.0, 0.0)
    >>> round(h2 - h, 3) == round(1.28 * 9.80665 * 2.0 / P.power_efficiency, 3)
    True
    """
    hover = power_w(profile, HOVER_SPEED_M_S, payload_kg)
    v = max(speed_m_s, HOVER_SPEED_M_S) if math.isfinite(speed_m_s) else HOVER_SPEED_M_S
    speed_part = power_w(profile, v, payload_kg) - hover
    if math.isfinite(climb_m_s) and climb_m_s > 0.0:
        mass = profile.body_mass_kg + profile.battery_mass_kg + payload_kg
        hover += mass * G_M_S2 * climb_m_s / profile.power_efficiency
    return hover, speed_part


@dataclass(frozen=True)
class FitStats:
    """Sufficient statistics of the fits over closed intervals (energies in J).

    ``h``/``s``/``y`` are an interval's hover part, speed part and measured consumption;
    ``x = h + s`` its prediction; weighted sums use the weight ``1/x``. ``airborne_s`` is the
    flight time the intervals span, ``dropped`` the intervals refused (ratio out of range).
    """

    n: int = 0
    sum_x: float = 0.0
    sum_y: float = 0.0
    w_hh: float = 0.0
    w_hs: float = 0.0
    w_ss: float = 0.0
    w_hy: float = 0.0
    w_sy: float = 0.0
    w_yy: float = 0.0
    airborne_s: float = 0.0
    predicted_pct: float = 0.0
    dropped: int = 0

    def plus_interval(
        self, h_j: float, s_j: float, y_j: float, airborne_s: float, pct: float
    ) -> FitStats:
        """These statistics with one more interval (``pct``: its prediction in % of the pack)."""
        x = h_j + s_j
        w = 1.0 / x
        return FitStats(
            self.n + 1,
            self.sum_x + x,
            self.sum_y + y_j,
            self.w_hh + w * h_j * h_j,
            self.w_hs + w * h_j * s_j,
            self.w_ss + w * s_j * s_j,
            self.w_hy + w * h_j * y_j,
            self.w_sy + w * s_j * y_j,
            self.w_yy + w * y_j * y_j,
            self.airborne_s + airborne_s,
            self.predicted_pct + pct,
            self.dropped,
        )

    def __add__(self, other: FitStats) -> FitStats:
        """Two sets of flights together.

        Examples
        --------
        >>> (FitStats(n=2, sum_x=3.0) + FitStats(n=1, sum_x=1.0, dropped=1)).n
        3
        """
        return FitStats(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))

    def to_dict(self) -> dict[str, float]:
        """Plain numbers (for the history file); inverse :meth:`from_dict`."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: object) -> FitStats:
        """From :meth:`to_dict`'s output; ``ValueError`` if malformed (unknown keys ignored).

        Examples
        --------
        >>> FitStats.from_dict(FitStats(n=3, sum_x=2.5).to_dict()) == FitStats(n=3, sum_x=2.5)
        True
        >>> FitStats.from_dict({"n": -1})
        Traceback (most recent call last):
        ...
        ValueError: energy fit statistics: n must be a finite number >= 0, got -1
        """
        if not isinstance(d, dict):
            raise ValueError(f"energy fit statistics must be an object, got {type(d).__name__}")
        vals: dict[str, Any] = {}
        for f in fields(cls):
            v = d.get(f.name, 0)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"energy fit statistics: {f.name} must be a number, got {v!r}")
            if f.name in ("n", "dropped", "sum_x", "sum_y", "airborne_s") and v < 0:
                raise ValueError(
                    f"energy fit statistics: {f.name} must be a finite number >= 0, got {v!r}"
                )
            vals[f.name] = int(v) if f.name in ("n", "dropped") else float(v)
        return cls(**vals)


@dataclass(frozen=True)
class EnergyFit:
    """A per-vehicle correction of the energy model.

    ``hover_scale`` multiplies the hover and climb power, ``speed_scale`` the speed-dependent
    part (equal for ``model == "scale"``; both 1 for ``"none"``: too little data); ``*_sd``
    their standard errors (``None`` when unknown); ``intervals`` the closed intervals fitted,
    ``airborne_s`` the flight time they span, ``measured_pct``/``predicted_pct`` their totals in %
    of the pack.
    """

    model: str
    hover_scale: float
    speed_scale: float
    hover_sd: float | None
    speed_sd: float | None
    intervals: int
    airborne_s: float
    predicted_pct: float
    measured_pct: float

    @property
    def known(self) -> bool:
        """Enough data for a correction."""
        return self.model != "none"

    def describe(self) -> str:
        """One line for the log.

        Examples
        --------
        >>> EnergyFit("scale", 0.42, 0.42, 0.01, 0.01, 30, 310.0, 150.0, 63.0).describe()
        'power x0.42 ± 0.01 (scale; 30 intervals, 310 s airborne, 63 % measured vs 150 % modelled)'
        >>> UNKNOWN_FIT.describe()
        'power x1 (unknown: too little data; 0 intervals)'
        """
        if not self.known:
            return f"power x1 (unknown: too little data; {self.intervals} intervals)"
        sd = "" if self.hover_sd is None else f" ± {self.hover_sd:.2f}"
        head = f"power x{self.hover_scale:.2f}{sd}"
        if self.model != "scale":
            ssd = "" if self.speed_sd is None else f" ± {self.speed_sd:.2f}"
            head = (
                f"hover power x{self.hover_scale:.2f}{sd}, speed term x{self.speed_scale:.2f}{ssd}"
            )
        return (
            f"{head} ({self.model}; {self.intervals} intervals, {self.airborne_s:.0f} s airborne, "
            f"{self.measured_pct:.0f} % measured vs {self.predicted_pct:.0f} % modelled)"
        )


UNKNOWN_FIT = EnergyFit("none", 1.0, 1.0, None, None, 0, 0.0, 0.0, 0.0)
"""No correction."""


def estimate(stats: FitStats) -> EnergyFit:
    """The correction the statistics support (module docstring: the fits and the rule).

    Examples
    --------
    >>> s = FitStats()
    >>> for h, sp, y in [(100.0, 0.0, 50.0), (100.0, 0.0, 52.0), (100.0, 0.0, 48.0)]:
    ...     s = s.plus_interval(h, sp, y, 10.0, 2.0)
    >>> e = estimate(s)
    >>> e.model, e.hover_scale, round(e.hover_sd, 4)
    ('scale', 0.5, 0.0115)
    """
    if stats.n < MIN_INTERVALS or stats.predicted_pct < MIN_PREDICTED_PCT or stats.sum_x <= 0.0:
        return EnergyFit(
            "none", 1.0, 1.0, None, None, stats.n, stats.airborne_s, stats.predicted_pct, 0.0
        )
    pct_per_j = stats.predicted_pct / stats.sum_x
    measured_pct = stats.sum_y * pct_per_j
    k = stats.sum_y / stats.sum_x
    rss1 = max(0.0, stats.w_yy - 2.0 * k * stats.sum_y + k * k * stats.sum_x)
    sd1 = math.sqrt(rss1 / (stats.n - 1) / stats.sum_x)
    one = EnergyFit(
        "scale", k, k, sd1, sd1, stats.n, stats.airborne_s, stats.predicted_pct, measured_pct
    )
    two = _two_factor(stats, rss1, measured_pct)
    return two if two is not None else one


def _two_factor(stats: FitStats, rss1: float, measured_pct: float) -> EnergyFit | None:
    """The two-factor fit if the rule admits it, else ``None``."""
    n = stats.n
    a, b, d = stats.w_hh, stats.w_hs, stats.w_ss
    if n < MIN_INTERVALS_TWO or a <= 0.0 or d <= 0.0:
        return None
    if abs(b) / math.sqrt(a * d) >= MAX_COLLINEARITY:
        return None
    det = a * d - b * b
    kh = (d * stats.w_hy - b * stats.w_sy) / det
    ks = (a * stats.w_sy - b * stats.w_hy) / det
    if not (kh > 0.0 and ks > 0.0):
        return None
    rss2 = max(1e-300, stats.w_yy - kh * stats.w_hy - ks * stats.w_sy)
    bic1 = n * math.log(max(rss1, 1e-300) / n) + 1.0 * math.log(n)
    bic2 = n * math.log(rss2 / n) + 2.0 * math.log(n)
    if not bic2 < bic1 - BIC_MARGIN:
        return None
    s2 = rss2 / (n - 2)
    return EnergyFit(
        "hover+speed",
        kh,
        ks,
        math.sqrt(s2 * d / det),
        math.sqrt(s2 * a / det),
        n,
        stats.airborne_s,
        stats.predicted_pct,
        measured_pct,
    )


def planning_fit(fit: EnergyFit) -> EnergyFit:
    """The fit if it is worth planning with, else :data:`UNKNOWN_FIT`.

    A factor counts when it differs from 1 by more than :data:`MIN_EFFECT` (5 %) *and* by more
    than :data:`SIGNIFICANT_SD` standard errors: a vehicle that draws what the model says keeps
    the model exactly (the mock), and noise never moves a plan by a few percent.

    Examples
    --------
    >>> planning_fit(EnergyFit("scale", 0.98, 0.98, 0.01, 0.01, 40, 400.0, 60.0, 59.0)).known
    False
    >>> planning_fit(EnergyFit("scale", 0.42, 0.42, 0.01, 0.01, 40, 400.0, 150.0, 63.0)).known
    True
    >>> planning_fit(EnergyFit("scale", 0.8, 0.8, 0.15, 0.15, 4, 40.0, 6.0, 5.0)).known
    False
    """
    if not fit.known:
        return UNKNOWN_FIT
    for k, sd in ((fit.hover_scale, fit.hover_sd), (fit.speed_scale, fit.speed_sd)):
        if abs(k - 1.0) > MIN_EFFECT and abs(k - 1.0) > SIGNIFICANT_SD * (sd or 0.0):
            return fit
    return UNKNOWN_FIT


def fit_to_dict(fit: EnergyFit) -> dict[str, Any]:
    """Plain data for the wire and the report (inverse :func:`fit_from_dict`)."""
    return asdict(fit)


def fit_from_dict(d: object) -> EnergyFit:
    """An :class:`EnergyFit` from plain data; ``ValueError`` if malformed (unknown keys ignored).

    Examples
    --------
    >>> f = EnergyFit("scale", 0.42, 0.42, 0.01, 0.01, 40, 400.0, 150.0, 63.0)
    >>> fit_from_dict(fit_to_dict(f)) == f
    True
    >>> fit_from_dict({"model": "scale", "hover_scale": -1})
    Traceback (most recent call last):
    ...
    ValueError: energy fit hover_scale must be a positive number, got -1
    """
    if not isinstance(d, dict):
        raise ValueError(f"energy fit must be an object, got {type(d).__name__}")
    model = d.get("model", "none")
    if model not in ("none", "scale", "hover+speed"):
        raise ValueError(f"energy fit model must be none, scale or hover+speed, got {model!r}")
    vals: dict[str, Any] = {"model": model}
    for f in fields(EnergyFit):
        if f.name == "model":
            continue
        v = d.get(f.name, None if f.name.endswith("_sd") else (1.0 if "scale" in f.name else 0))
        if v is None and f.name.endswith("_sd"):
            vals[f.name] = None
            continue
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"energy fit {f.name} must be a number, got {v!r}")
        if ("scale" in f.name and v <= 0) or v < 0:
            raise ValueError(f"energy fit {f.name} must be a positive number, got {v!r}")
        vals[f.name] = int(v) if f.name == "intervals" else float(v)
    return EnergyFit(**vals)


def apply_fit(profile: DroneProfile, fit: EnergyFit) -> DroneProfile:
    """``profile`` drawing what the fit says (unchanged for an unknown fit).

    Examples
    --------
    >>> from companion.core.energy import PAPER_PROFILE as P
    >>> apply_fit(P, UNKNOWN_FIT) is P
    True
    >>> q = apply_fit(P, EnergyFit("scale", 0.5, 0.5, 0.0, 0.0, 9, 90.0, 20.0, 10.0))
    >>> round(power_w(q, 20.0, 0.5) / power_w(P, 20.0, 0.5), 6)
    0.5
    """
    if not fit.known:
        return profile
    return profile.with_power_scale(fit.hover_scale, fit.speed_scale)


def swarm_fit(fits: list[EnergyFit]) -> EnergyFit:
    """The correction the swarm plans with: the hungriest member bounds it (like the slowest
    bounds the speed, :func:`companion.core.envelope.swarm_envelope`): the largest hover and
    speed factors, a member whose fit is unknown counting as the model as written (factor 1);
    unknown when that member bounds it (or there are none).

    Examples
    --------
    >>> a = EnergyFit("scale", 0.5, 0.5, 0.01, 0.01, 9, 90.0, 20.0, 10.0)
    >>> b = EnergyFit("scale", 0.7, 0.7, 0.02, 0.02, 5, 60.0, 10.0, 7.0)
    >>> s = swarm_fit([a, b])
    >>> s.hover_scale, s.intervals
    (0.7, 5)
    >>> swarm_fit([a, UNKNOWN_FIT]).known  # a drone never measured: the model for all
    False
    >>> swarm_fit([EnergyFit("scale", 1.6, 1.6, 0.1, 0.1, 9, 90.0, 20.0, 32.0), UNKNOWN_FIT]).known
    True
    >>> swarm_fit([]).known
    False
    """
    if not fits:
        return UNKNOWN_FIT
    hover = max(fits, key=lambda f: f.hover_scale)
    speed = max(fits, key=lambda f: f.speed_scale)
    if not (hover.known and speed.known):
        return UNKNOWN_FIT
    if hover is speed:
        return hover
    return EnergyFit(
        "hover+speed",
        hover.hover_scale,
        speed.speed_scale,
        hover.hover_sd,
        speed.speed_sd,
        min(hover.intervals, speed.intervals),
        min(hover.airborne_s, speed.airborne_s),
        hover.predicted_pct,
        hover.measured_pct,
    )


class EnergyFitter:
    """Folds telemetry samples into closed intervals (:class:`FitStats`); sans-IO.

    Parameters
    ----------
    step_pct : float
        An interval closes once the measured consumption grew this much (1: whole percents).
    stats : FitStats, optional
        Statistics to continue from (a restarted companion's, this flight's).
    """

    def __init__(self, step_pct: float = 1.0, stats: FitStats | None = None) -> None:
        if not step_pct > 0.0:
            raise ValueError(f"step_pct must be positive, got {step_pct!r}")
        self.step_pct = step_pct
        self.base = stats if stats is not None else FitStats()
        """The statistics continued from."""
        self.stats = self.base
        self.closed: list[tuple[float, float, float, float, float, float]] = []
        """The intervals closed here: (end t_s, hover J, speed J, measured J, airborne s, %)."""
        self.bad_samples = 0
        """Samples refused (not finite, time going back)."""
        self._last: tuple[float, float, bool, float, float, float] | None = None
        self._start_pct: float | None = None  # the reading the open interval began at
        self._h_j = self._s_j = self._air_s = 0.0

    def _restart(self, pct: float | None) -> None:
        self._start_pct = pct
        self._h_j = self._s_j = self._air_s = 0.0

    def sample(
        self,
        profile: DroneProfile,
        t_s: float,
        consumed_pct: float,
        airborne: bool,
        speed_m_s: float,
        climb_m_s: float,
        payload_kg: float,
    ) -> bool:
        """One sample (``profile``: the uncorrected model, with this vehicle's pack); True
        when it closed an interval."""
        if not (math.isfinite(t_s) and math.isfinite(consumed_pct) and math.isfinite(payload_kg)):
            self.bad_samples += 1
            return False
        last = self._last
        if last is not None and t_s < last[0]:
            self.bad_samples += 1
            self._last = None
            self._restart(None)
            return False
        self._last = (t_s, consumed_pct, airborne, speed_m_s, climb_m_s, payload_kg)
        if last is None:
            return False
        t0, pct0, air0, v0, vz0, m0 = last
        if consumed_pct < pct0 - self.step_pct:  # charged, swapped or reset: align again
            self._restart(None)
            return False
        if self._start_pct is None:
            if consumed_pct > pct0 + 1e-9:  # the first change of the reading: align here
                self._restart(consumed_pct)
            return False
        dt = t_s - t0
        if air0 and dt > 0.0:
            h, s = power_parts_w(profile, v0, vz0, m0)
            self._h_j += h * dt
            self._s_j += s * dt
            self._air_s += dt
        grown = consumed_pct - self._start_pct
        if grown < self.step_pct - 1e-9:
            return False
        x = self._h_j + self._s_j
        y = grown / 100.0 * profile.battery_capacity_j
        if x <= 0.0 or not RATIO_MIN <= y / x <= RATIO_MAX:
            self.stats = FitStats(**{**asdict(self.stats), "dropped": self.stats.dropped + 1})
        else:
            pct = 100.0 * x / profile.battery_capacity_j
            self.stats = self.stats.plus_interval(self._h_j, self._s_j, y, self._air_s, pct)
            self.closed.append((t_s, self._h_j, self._s_j, y, self._air_s, pct))
        self._restart(consumed_pct)
        return True

    def truncate_after(self, t_s: float) -> int:
        """Forget the intervals closed here that end after ``t_s`` (a soft failure's onset: its
        extra draw is not the airframe's) and the open one; returns how many were dropped.

        Examples
        --------
        >>> from companion.core.energy import PHANTOM3_PROFILE as P
        >>> f = EnergyFitter()
        >>> for t in range(12):
        ...     _ = f.sample(P, 10.0 * t, float(t), True, 5.0, 0.0, 0.0)
        >>> f.stats.n, f.truncate_after(55.0), f.stats.n
        (10, 6, 4)
        """
        keep = [c for c in self.closed if c[0] <= t_s]
        dropped = len(self.closed) - len(keep)
        stats = self.base
        for _, h, s, y, air, pct in keep:
            stats = stats.plus_interval(h, s, y, air, pct)
        self.stats = FitStats(**{**asdict(stats), "dropped": self.stats.dropped})
        self.closed = keep
        self._restart(None)
        return dropped
