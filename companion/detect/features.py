"""Online, causal per-sample features for the supervised detector (sans-IO, rate-free).

Every channel is updated when *its* value arrives (the sources' own rates: 20-Hz ALFA rows,
2.5-Hz raw ALFA IMU, the MAVLink messages' rates live), with time-based exponentially weighted
means, so the features do not depend on the sample rate:

* ``lvl:<c>`` the fast mean (``TAU_FAST_S``) of the value, ``rms:<c>`` the square root of the
  fast mean of its square (cross-flight levels: the same airframe's post-fault telemetry looks
  alike from flight to flight);
* ``z:<c>`` the fast mean of the per-flight z-score (round 1's normaliser of
  :mod:`companion.detect.core`: warm-up Welford statistics, then an exponentially weighted,
  Huber-clipped mean/variance);
* ``trend:<c>`` fast mean minus slow mean (``TAU_SLOW_S``): e.g. an airspeed decay or a drop
  of the body-x specific force after an engine failure;
* round 3 (feature set ``P``): ``slope:<c>`` = (fast mean - mid mean) / (``TAU_MID_S`` -
  ``TAU_FAST_S``), a causal rate of change (units of ``c`` per s), and ``cmd:climb_m_s`` =
  ``slope:alt_error_m - lvl:vel_d_m_s``, the *commanded* climb rate: ArduPlane's altitude error
  is target minus current altitude (``Plane::calc_altitude_error_cm``, ArduPlane/altitude.cpp),
  so d(target)/dt = d(alt_error)/dt + climb rate (a landing approach: commanded descent with a
  flat error; an engine failure: sink with a growing error, commanded climb near 0).

``rls:*`` channels are the a priori residuals of the RLS models of
:data:`companion.detect.core.RLS_PAIRS` (Keipour, Mousaei & Scherer, ICRA 2019), computed here.
The feature sets ``A``, ``B``, ``C`` are those pre-registered in docs/detection.md (round 2),
``P`` = ``C`` + the phase features (round 3), ``Y`` = ``P`` + level, RMS and z of the yaw error
(round 4; the rudder's commanded - measured residual, ALFA ``delta_yaw``).

Examples
--------
>>> tr = FeatureTracker(warmup_s=1.0)
>>> for i in range(40):
...     tr.update({"aspd_error_m_s": 2.0}, 0.1 * i)
>>> round(tr.values()[FEATURE_INDEX["lvl:aspd_error_m_s"]], 3)
2.0
>>> tr.warm(3.9)
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from companion.detect.core import DEAD_SD_FRAC, DEFAULT_CHANNELS, RLS_PAIRS
from companion.detect.normaliser import RunningNorm
from companion.detect.rls import RlsPair

TAU_FAST_S = 1.0
TAU_SLOW_S = 10.0
TAU_MID_S = 3.0
WARMUP_S = 25.0
"""Seconds from the first sample before features are used (round 1's chosen warm-up)."""
NORM_TAU_S = 120.0
Z_CAP = 4.0
SIGMA_FLOOR_FRAC = 0.05
GAP_S = 1.0
"""A channel silent for longer restarts its fast/slow means from the new value."""

RESIDUALS: tuple[str, ...] = DEFAULT_CHANNELS
MODEL_RESIDUALS: tuple[str, ...] = tuple(RLS_PAIRS)
RATES: tuple[str, ...] = ("ang_vel_x_rad_s", "ang_vel_y_rad_s", "ang_vel_z_rad_s")
FORCES: tuple[str, ...] = ("lin_acc_x_m_s2", "lin_acc_y_m_s2", "lin_acc_z_m_s2")
TREND_CHANNELS: tuple[str, ...] = (
    "aspd_error_m_s",
    "alt_error_m",
    "vel_d_m_s",
    "lin_acc_x_m_s2",
    "lin_acc_z_m_s2",
)
BASE_CHANNELS: tuple[str, ...] = RESIDUALS + RATES + FORCES + ("vel_d_m_s",)
"""Sample channels rounds 2-3 read (the RLS inputs are among them)."""
YAW_CHANNELS: tuple[str, ...] = ("yaw_error_deg",)
"""Round 4: ALFA ``delta_yaw``; live NAV_CONTROLLER_OUTPUT.nav_bearing - ATTITUDE.yaw."""
WIDE_CHANNELS: tuple[str, ...] = BASE_CHANNELS + YAW_CHANNELS
"""Sample channels the tracker reads (round 4's feature set ``Y`` needs the yaw error)."""
WATCHED: tuple[str, ...] = (
    RESIDUALS + MODEL_RESIDUALS + RATES + FORCES + ("vel_d_m_s",) + YAW_CHANNELS
)

_RM = RESIDUALS + MODEL_RESIDUALS
_A = tuple(f"lvl:{c}" for c in _RM) + tuple(f"rms:{c}" for c in _RM)
_B = _A + tuple(f"z:{c}" for c in _RM)
_C = (
    _B
    + tuple(f"trend:{c}" for c in TREND_CHANNELS)
    + tuple(f"rms:{c}" for c in RATES + FORCES)
    + tuple(f"z:{c}" for c in RATES + FORCES)
)
SLOPE_CHANNELS: tuple[str, ...] = ("alt_error_m", "aspd_error_m_s", "vel_d_m_s")
CLIMB_CMD = "cmd:climb_m_s"
_P = (*_C, "lvl:vel_d_m_s", *(f"slope:{c}" for c in SLOPE_CHANNELS), CLIMB_CMD)
_Y = (*_P, *(f"{k}:{c}" for c in YAW_CHANNELS for k in ("lvl", "rms", "z")))
FEATURE_SETS: dict[str, tuple[str, ...]] = {"A": _A, "B": _B, "C": _C, "P": _P, "Y": _Y}
"""Pre-registered feature sets (docs/detection.md, rounds 2-4); each extends the previous."""
FEATURES: tuple[str, ...] = _Y
FEATURE_INDEX: dict[str, int] = {n: i for i, n in enumerate(FEATURES)}


@dataclass
class _Track:
    fast: float = math.nan
    fast_sq: float = math.nan
    slow: float = math.nan
    mid: float = math.nan
    zfast: float = math.nan
    last_t: float | None = None
    norm: RunningNorm = field(default_factory=RunningNorm)  # per-flight normaliser (round 1's)


def _ew(old: float, new: float, a: float) -> float:
    return new if math.isnan(old) else old + a * (new - old)


class FeatureTracker:
    """Per-channel running features of one flight; :meth:`values` gives :data:`FEATURES`.

    ``update(values, t_s)`` with one sample's ``{channel: value}`` (finite values only are
    used); times must not go back (the caller drops late samples).
    """

    def __init__(self, *, warmup_s: float = WARMUP_S, rls_tau_s: float = 20.0) -> None:
        self.warmup_s = warmup_s
        self._tr: dict[str, _Track] = {c: _Track() for c in WATCHED}
        self._pairs = [RlsPair(*RLS_PAIRS[c], tau_s=rls_tau_s) for c in MODEL_RESIDUALS]
        self._t0: float | None = None

    def warm(self, t_s: float) -> bool:
        """Past the warm-up at ``t_s``."""
        return self._t0 is not None and t_s - self._t0 >= self.warmup_s

    def update(self, values: Mapping[str, float], t_s: float) -> None:
        """Fold in one sample at ``t_s``."""
        if self._t0 is None:
            self._t0 = t_s
        vals = {c: v for c, v in values.items() if c in self._tr and math.isfinite(v)}
        for p in self._pairs:
            r = p.step(vals, t_s)
            if r is not None and math.isfinite(r):
                vals[p.name] = r
        warm = t_s - self._t0 < self.warmup_s
        for c, v in vals.items():
            self._one(self._tr[c], v, t_s, warm)

    def _one(self, st: _Track, v: float, t: float, warm: bool) -> None:
        dt = math.inf if st.last_t is None else t - st.last_t
        if dt > GAP_S:
            st.fast = st.slow = st.fast_sq = st.mid = math.nan
        if math.isfinite(dt):
            a_f = 1.0 - math.exp(-max(dt, 0.0) / TAU_FAST_S)
            a_s = 1.0 - math.exp(-max(dt, 0.0) / TAU_SLOW_S)
            a_m = 1.0 - math.exp(-max(dt, 0.0) / TAU_MID_S)
        else:
            a_f = a_s = a_m = 1.0
        st.fast = _ew(st.fast, v, a_f)
        st.fast_sq = _ew(st.fast_sq, v * v, a_f)
        st.slow = _ew(st.slow, v, a_s)
        st.mid = _ew(st.mid, v, a_m)
        st.last_t = t
        z = self._z(st, v, min(max(dt, 0.0), 1.0) if math.isfinite(dt) else 0.0, warm)
        if z is not None:
            st.zfast = _ew(st.zfast, z, a_f)

    def _z(self, st: _Track, v: float, dt: float, warm: bool) -> float | None:
        z = st.norm.z(
            v,
            dt,
            warm,
            floor_frac=SIGMA_FLOOR_FRAC,
            dead_frac=DEAD_SD_FRAC,
            tau_s=NORM_TAU_S,
            z_cap=Z_CAP,
        )
        return None if z is None else max(-10.0, min(10.0, z))

    def values(self) -> list[float]:
        """The current :data:`FEATURES` (``NaN``: not available yet)."""
        out: list[float] = []
        tr = self._tr
        for name in FEATURES:
            kind, c = name.split(":", 1)
            if kind == "cmd":
                out.append(_climb_cmd(tr["alt_error_m"], tr["vel_d_m_s"]))
                continue
            st = tr[c]
            if kind == "lvl":
                out.append(st.fast)
            elif kind == "rms":
                out.append(math.sqrt(st.fast_sq) if st.fast_sq >= 0 else math.nan)
            elif kind == "z":
                out.append(st.zfast)
            elif kind == "slope":
                out.append(_slope(st))
            else:
                out.append(st.fast - st.slow)
        return out


def _slope(st: _Track) -> float:
    return (st.fast - st.mid) / (TAU_MID_S - TAU_FAST_S)


def _climb_cmd(alt_err: _Track, vel_d: _Track) -> float:
    """Commanded climb rate (m/s, up): d(alt_error)/dt - sink rate (alt_error = target - alt)."""
    return _slope(alt_err) - vel_d.fast


def channel_of(feature: str) -> str:
    """The channel a feature is computed from (``cmd:climb_m_s``: the altitude error).

    >>> channel_of("trend:aspd_error_m_s")
    'aspd_error_m_s'
    >>> channel_of("cmd:climb_m_s")
    'alt_error_m'
    """
    if feature == CLIMB_CMD:
        return "alt_error_m"
    return feature.split(":", 1)[1]
