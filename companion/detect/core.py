"""The online fault detector: per-flight self-normalised residuals, a time-integrated CUSUM.

For every configured channel (commanded-minus-measured residuals such as ``roll_error_deg`` or
``aspd_error_m_s``, and measured rates such as ``ang_vel_x_rad_s``) the detector learns *this
flight's* normal level and spread during a warm-up (Welford mean/variance), then keeps them up
to date with an exponentially weighted mean/variance of time constant ``tau_s``; a deviation
enters the update clipped to ``z_cap`` sigmas (a Huber-type robust update: an outlier or a fault
is learnt as normal only slowly, a flight that turns harder than in its warm-up still widens
its spread). Each new value gives a
z-score ``z = (v - mean) / sigma``; Page's two-sided CUSUM integrated over *time*

    S+ <- max(0, S+ + (z - k_z) * dt),  S- <- max(0, S- + (-z - k_z) * dt)    (units: z·s)

raises an alarm when ``max over channels of max(S+, S-) >= h_z_s``. Time integration makes the
statistic independent of the sample rate (20 Hz ALFA rows, 2.5 Hz raw IMU, 10 Hz live
ATTITUDE), and the z-scores make the thresholds independent of airframe and units: the same
``k_z``/``h_z_s`` apply to the ALFA fixed-wing and to the mock quadrotor.

Why this design: Keipour, Mousaei & Scherer (ICRA 2019, "Automatic real-time anomaly detection
for autonomous aerial vehicles") model correlated input/output pairs online (recursive least
squares) and threshold the normalised residual; the autopilot's own *commanded - measured*
errors (NAV_CONTROLLER_OUTPUT) are the simplest input/output residual, the CUSUM is Page's
(1954) sequential test, and the per-flight normalisation replaces a model of the airframe.

The detector latches: the first alarm is returned once; call :meth:`OnlineDetector.reset` for a
new flight. It never raises for bad input (non-finite values/times, times going back are
dropped and counted in ``stats``) and reads no clock: time is passed in.

Examples
--------
>>> cfg = DetectorConfig(channels=("aspd_error_m_s",), k_z=2.0, h_z_s=1.0, warmup_s=5.0)
>>> det = OnlineDetector(cfg)
>>> hits = [det.feed({"aspd_error_m_s": 0.1 * (-1) ** i}, 0.1 * i) for i in range(100)]
>>> any(hits)
False
>>> hit = next(d for i in range(100, 200) if (d := det.feed({"aspd_error_m_s": 5.0}, 0.1 * i)))
>>> hit.channels, round(hit.t_s, 1)
(('aspd_error_m_s',), 10.0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from companion.detect.normaliser import RunningNorm
from companion.detect.rls import RlsPair
from companion.features.samples import Sample

if TYPE_CHECKING:
    from companion.detect.heads import HeadsModel
    from companion.detect.logit import FaultModel, ModelScorer
    from companion.detect.novelty import RangeModel, RangeScorer

DT_MAX_S = 1.0
"""A gap longer than this counts as this long in the CUSUM (a link outage is not evidence)."""

DEAD_SD_FRAC = 1e-4
"""A channel whose warm-up spread is below ``DEAD_SD_FRAC x (1 + RMS)`` is not watched: it did
not vary (e.g. the mock's attitude residual, exactly 0 up to float rounding), so it has no
normal spread to compare against."""

DEFAULT_CHANNELS: tuple[str, ...] = (
    "roll_error_deg",
    "pitch_error_deg",
    "aspd_error_m_s",
    "alt_error_m",
    "xtrack_error_m",
)

RLS_PAIRS: dict[str, tuple[str, tuple[str, ...]]] = {
    "rls:ang_vel_x_rad_s": ("ang_vel_x_rad_s", ("roll_error_deg",)),
    "rls:ang_vel_y_rad_s": ("ang_vel_y_rad_s", ("pitch_error_deg",)),
    "rls:ang_vel_z_rad_s": ("ang_vel_z_rad_s", ("ang_vel_x_rad_s", "roll_error_deg")),
    "rls:aspd_error_m_s": ("aspd_error_m_s", ("pitch_error_deg", "vel_d_m_s")),
    "rls:roll_error_deg": ("roll_error_deg", ("ang_vel_x_rad_s",)),
    "rls:pitch_error_deg": ("pitch_error_deg", ("ang_vel_y_rad_s",)),
}
"""Model-residual channels ``rls:<output>``: output <- inputs (ARX(1) RLS, :mod:`.rls`):
roll rate from the roll error (ailerons), pitch rate from the pitch error (elevator), yaw rate
from roll rate and roll error (rudder, coordinated turns), airspeed error from pitch error and
sink rate (engine: no thrust), and the attitude errors from the body rates."""


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of the :class:`OnlineDetector` (see :mod:`companion.detect.offline`).

    Attributes
    ----------
    channels : tuple of str
        Sample channels watched (names of :data:`companion.features.samples.CHANNELS`).
    k_z : float
        CUSUM allowance: ``|z|`` below this is normal and drains the sum.
    h_z_s : float
        Alarm threshold on the time-integrated excess (z·s).
    warmup_s : float
        Seconds from the first sample used only to learn the flight's normal level.
    tau_s : float
        Time constant of the running mean/variance after the warm-up.
    z_cap : float
        Deviations enter the running update clipped to ``z_cap`` sigmas.
    sigma_floor_frac : float
        ``sigma >= sigma_floor_frac * (warm-up RMS) + 1e-6`` (a constant channel cannot make
        every small change infinite).
    hints : tuple of (channel, fault)
        Fault hint per channel that fires first (learnt from training flights; may be empty).
    rls_tau_s : float
        Memory of the RLS models behind ``rls:*`` channels (:data:`RLS_PAIRS`).
    model : LogitModel, TreeModel, HeadsModel or RangeModel, optional
        The supervised detector (:mod:`companion.detect.logit`, :mod:`companion.detect.trees`;
        round 2 of docs/detection.md; :mod:`companion.detect.heads`, round 3) or round 5's
        novelty count (:mod:`companion.detect.novelty`: the alarm is its held count reaching
        ``k``):
        when set, the alarm is the model's log-odds CUSUM (its ``allowance``/``threshold``)
        over :mod:`companion.detect.features`, after ``warmup_s``; ``channels`` then only
        lists the sample channels read, and ``k_z``/``h_z_s``/``tau_s`` are not used.
    """

    channels: tuple[str, ...] = DEFAULT_CHANNELS
    k_z: float = 2.0
    h_z_s: float = 2.0
    warmup_s: float = 10.0
    tau_s: float = 30.0
    z_cap: float = 4.0
    sigma_floor_frac: float = 0.05
    hints: tuple[tuple[str, str], ...] = ()
    rls_tau_s: float = 20.0
    model: FaultModel | HeadsModel | RangeModel | None = None

    def __post_init__(self) -> None:
        if not self.channels:
            raise ValueError("detector: channels must not be empty")
        for c in self.channels:
            if c.startswith("rls:") and c not in RLS_PAIRS:
                raise ValueError(f"detector: unknown model channel {c!r}")
        for name in ("k_z", "h_z_s", "tau_s", "z_cap"):
            if not getattr(self, name) > 0:
                raise ValueError(f"detector: {name} must be positive")
        if not self.warmup_s >= 0 or not self.sigma_floor_frac >= 0:
            raise ValueError("detector: warmup_s and sigma_floor_frac must be >= 0")


@dataclass(frozen=True)
class Detection:
    """An alarm of the online detector.

    Attributes
    ----------
    t_s : float
        Time of the sample that raised it (the caller's clock).
    score : float
        The CUSUM value ``max_channel S`` (z·s) at the alarm.
    channels : tuple of str
        Channels whose sum reached the threshold, highest first.
    fault_hint : str
        Likely fault type (from :attr:`DetectorConfig.hints`; ``""`` unknown).
    """

    t_s: float
    score: float
    channels: tuple[str, ...]
    fault_hint: str = ""


@dataclass
class DetectorStats:
    """Counters of an :class:`OnlineDetector`."""

    samples: int = 0
    values: int = 0
    dropped: int = 0
    late: int = 0


@dataclass
class _Channel:
    norm: RunningNorm = field(default_factory=RunningNorm)
    last_t: float | None = None
    s: float = 0.0
    s_pos: float = 0.0
    s_neg: float = 0.0


@dataclass
class OnlineDetector:
    """Causal, latched residual-CUSUM detector over raw-rate samples (sans-IO).

    ``feed(sample, t_s)`` with a :class:`~companion.features.samples.Sample` or a plain
    ``{channel: value}`` mapping; channels not configured are ignored.
    """

    cfg: DetectorConfig
    stats: DetectorStats = field(default_factory=DetectorStats)
    detection: Detection | None = None
    score: float = 0.0
    _ch: dict[str, _Channel] = field(default_factory=dict)
    _pairs: list[RlsPair] = field(default_factory=list)
    _t0: float | None = None
    _last_t: float | None = None
    _scorer: ModelScorer | RangeScorer | None = None

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the flight (a new flight learns its own normal)."""
        self._ch = {c: _Channel() for c in self.cfg.channels}
        self._pairs = [
            RlsPair(*RLS_PAIRS[c], tau_s=self.cfg.rls_tau_s)
            for c in self.cfg.channels
            if c.startswith("rls:")
        ]
        self._t0 = self._last_t = None
        self.detection = None
        self.score = 0.0
        self._scorer = None
        model = self.cfg.model
        if model is not None:
            from companion.detect.logit import ModelScorer
            from companion.detect.novelty import RangeModel, RangeScorer

            kw = {"warmup_s": self.cfg.warmup_s, "rls_tau_s": self.cfg.rls_tau_s}
            if isinstance(model, RangeModel):
                self._scorer = RangeScorer(model, **kw)
            else:
                self._scorer = ModelScorer(model, **kw)

    def channel_scores(self) -> dict[str, float]:
        """Current CUSUM value per channel (z·s)."""
        return {c: st.s for c, st in self._ch.items()}

    def feed(self, sample: Sample | Mapping[str, float], t_s: float) -> Detection | None:
        """One sample at ``t_s``; the :class:`Detection` on the first alarm, else ``None``."""
        if self._scorer is not None:
            return self._feed_model(self._scorer, sample, t_s)
        k = self.cfg.k_z
        for name, z, dt in self.zscores(sample, t_s):
            st = self._ch[name]
            st.s_pos = max(0.0, st.s_pos + (z - k) * dt)
            st.s_neg = max(0.0, st.s_neg + (-z - k) * dt)
            st.s = max(st.s_pos, st.s_neg)
        self.score = max((st.s for st in self._ch.values()), default=0.0)
        if self.detection is None and self.score >= self.cfg.h_z_s and self._last_t is not None:
            fired = sorted(
                (c for c, st in self._ch.items() if st.s >= self.cfg.h_z_s),
                key=lambda c: -self._ch[c].s,
            )
            hint = dict(self.cfg.hints).get(fired[0], "") if fired else ""
            self.detection = Detection(self._last_t, self.score, tuple(fired), hint)
            return self.detection
        return None

    def _feed_model(
        self, scorer: ModelScorer | RangeScorer, sample: Sample | Mapping[str, float], t_s: float
    ) -> Detection | None:
        if not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            self.stats.dropped += 1
            return None
        t = float(t_s)
        if self._last_t is not None and t < self._last_t:
            self.stats.late += 1
            return None
        self._last_t = t
        self.stats.samples += 1
        items = sample.values if isinstance(sample, Sample) else tuple(sample.items())
        values: dict[str, float] = {}
        for name, v in items:
            if isinstance(v, (int, float)) and math.isfinite(v):
                values[name] = float(v)
                self.stats.values += 1
            else:
                self.stats.dropped += 1
        self.score = scorer.step(values, t)
        if self.detection is None and scorer.fired():
            fired = scorer.top_channels()
            hint = scorer.fired_head() or (dict(self.cfg.hints).get(fired[0], "") if fired else "")
            self.detection = Detection(t, self.score, fired, hint)
            return self.detection
        return None

    def zscores(
        self, sample: Sample | Mapping[str, float], t_s: float
    ) -> list[tuple[str, float, float]]:
        """Normalise one sample: ``(channel, z, dt_s)`` for each watched channel past warm-up.

        Updates the running statistics (and the RLS models) but not the CUSUM sums; ``feed``
        is this plus the CUSUM (the offline grid search runs several allowances on one pass).
        """
        if not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            self.stats.dropped += 1
            return []
        t = float(t_s)
        if self._last_t is not None and t < self._last_t:
            self.stats.late += 1
            return []
        self._last_t = t
        if self._t0 is None:
            self._t0 = t
        self.stats.samples += 1
        items = sample.values if isinstance(sample, Sample) else tuple(sample.items())
        if self._pairs:
            values = {n: v for n, v in items if isinstance(v, (int, float)) and math.isfinite(v)}
            derived = [(p.name, p.step(values, t)) for p in self._pairs]
            items = tuple(items) + tuple((n, r) for n, r in derived if r is not None)
        warm = t - self._t0 < self.cfg.warmup_s
        out: list[tuple[str, float, float]] = []
        for name, value in items:
            st = self._ch.get(name)
            if st is None:
                continue
            try:
                v = float(value)
            except (TypeError, ValueError):
                self.stats.dropped += 1
                continue
            if not math.isfinite(v):
                self.stats.dropped += 1
                continue
            self.stats.values += 1
            got = self._normalise(st, v, t, warm)
            if got is not None:
                out.append((name, got[0], got[1]))
        return out

    def _normalise(
        self, st: _Channel, v: float, t: float, warm: bool
    ) -> tuple[float, float] | None:
        cfg = self.cfg
        dt = 0.0 if st.last_t is None else min(max(t - st.last_t, 0.0), DT_MAX_S)
        z = st.norm.z(
            v,
            dt,
            warm,
            floor_frac=cfg.sigma_floor_frac,
            dead_frac=DEAD_SD_FRAC,
            tau_s=cfg.tau_s,
            z_cap=cfg.z_cap,
        )
        st.last_t = t
        return None if z is None else (z, dt)
