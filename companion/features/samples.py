"""Raw-rate samples: the feature pipeline's channels per message / per row, at the sources' rates.

The 1-s :class:`~companion.features.vectors.FeatureVector` averages a second away; a fault
detector wants every sample. This module yields the *same* channels, with the same names, frames
and units (the one mapping, :func:`companion.features.window.message_pairs`), one sample per
MAVLink message as it arrives or per row of an ALFA CSV, plus two commanded-minus-measured
residual channels the 1-s vectors do not carry (:data:`EXTRA_CHANNELS`):

=================  ====================================================  =======================
channel            MAVLink (live)                                        ALFA
=================  ====================================================  =======================
roll_error_deg     NAV_CONTROLLER_OUTPUT.nav_roll - degrees(ATTITUDE.     processed ``delta_roll``;
                   roll) (the newest ATTITUDE)                            raw nav_info/roll
                                                                          commanded - measured
pitch_error_deg    NAV_CONTROLLER_OUTPUT.nav_pitch - degrees(ATTITUDE.    ``delta_pitch``; raw
                   pitch)                                                 nav_info/pitch
yaw_error_deg      NAV_CONTROLLER_OUTPUT.nav_bearing - degrees(ATTITUDE.  ``delta_yaw`` wrapped;
                   yaw), wrapped to [-180, 180) (round 4)                 raw nav_info/yaw
=================  ====================================================  =======================

(mavros fills nav_info/roll and /pitch from exactly those two messages, so the live and the ALFA
residuals are the same quantity. ``nav_bearing`` is MAVLink's "current desired heading" (int16,
deg; common.xml NAV_CONTROLLER_OUTPUT, mavros_msgs/NavControllerOutput.msg); ALFA's raw
``nav_info/yaw`` carries integer ``commanded`` values in +-179 and non-integer ``measured`` in
+-180 (ATTITUDE.yaw in degrees). ALFA's processed ``delta_yaw`` is not wrapped (values to
+-356), so :func:`wrap_deg` is applied to it. A NAV_CONTROLLER_OUTPUT without ``nav_bearing``
gives no yaw error, the other channels as before.)

* :class:`MessageSampler` (sans-IO): ``sample(msg, now_s) -> Sample | None`` per live message.
* :class:`SampleSeries`: a flight's samples as arrays (rows = samples, ``NaN`` = the sample does
  not carry that channel); :func:`series_from_rows` builds one, the ALFA loaders attach one to
  each :class:`~companion.features.vectors.Flight` (``flight.samples``).

Examples
--------
>>> from types import SimpleNamespace as NS
>>> s = MessageSampler()
>>> att = NS(get_type=lambda: "ATTITUDE", roll=0.1, pitch=0.0, yaw=0.0,
...          rollspeed=0.5, pitchspeed=0.0, yawspeed=0.0)
>>> s.sample(att, 1.0).get("ang_vel_x_rad_s")
0.5
>>> nav = NS(get_type=lambda: "NAV_CONTROLLER_OUTPUT", nav_roll=10.0, nav_pitch=0.0,
...          alt_error=0.0, aspd_error=0.0, xtrack_error=0.0, wp_dist=5)
>>> round(s.sample(nav, 1.05).get("roll_error_deg"), 2)
4.27
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.features.vectors import ASPD_ERROR_SCALE, FEATURES, FloatArray
from companion.features.window import message_pairs

EXTRA_CHANNELS: tuple[str, ...] = ("roll_error_deg", "pitch_error_deg", "yaw_error_deg")
"""Commanded-minus-measured attitude residuals (samples only; not in the 1-s vectors)."""

CHANNELS: tuple[str, ...] = FEATURES + EXTRA_CHANNELS
"""Sample channel names: the 1-s features (same names and units) plus :data:`EXTRA_CHANNELS`."""

CH_IDX: dict[str, int] = {name: i for i, name in enumerate(CHANNELS)}

ATTITUDE_MAX_AGE_S = 1.0
"""An attitude residual needs an ATTITUDE no older than this (else the residual is not formed)."""


@dataclass(frozen=True)
class Sample:
    """One message's (or one CSV row's) channel values.

    Attributes
    ----------
    t_s : float
        When it was received (the caller's clock: vehicle/monotonic s, or the flight's clock).
    values : tuple of (channel, value)
        Only the channels this sample carries, finite values only.
    source : str
        The MAVLink message type (or ``"alfa"`` for a CSV row).
    """

    t_s: float
    values: tuple[tuple[str, float], ...]
    source: str = ""

    def get(self, channel: str) -> float:
        """The value of ``channel`` (``NaN`` if this sample does not carry it)."""
        for name, v in self.values:
            if name == channel:
                return v
        return math.nan


@dataclass
class SamplerStats:
    """Counters of a :class:`MessageSampler` (monotonically increasing)."""

    samples: int = 0
    ignored_type: int = 0
    dropped_values: int = 0
    bad_time: int = 0


class MessageSampler:
    """Per-message channel extraction for live telemetry (sans-IO, no clock).

    Parameters
    ----------
    aspd_error_scale, raw_imu_scaled
        As :class:`~companion.features.window.FeatureWindow` (the same mapping).

    ``sample`` never raises for bad input: unknown types, non-finite values and bad times are
    dropped and counted in ``stats``.
    """

    def __init__(
        self, *, aspd_error_scale: float = ASPD_ERROR_SCALE, raw_imu_scaled: bool = True
    ) -> None:
        self.aspd_error_scale = aspd_error_scale
        self.raw_imu_scaled = raw_imu_scaled
        self.stats = SamplerStats()
        self._att: tuple[float, float, float] | None = None  # (t_s, roll_deg, pitch_deg)
        self._yaw_deg: float = math.nan  # of the same ATTITUDE (NaN: none or not finite)

    def sample(self, msg: Any, now_s: float) -> Sample | None:
        """The sample of one message received at ``now_s`` (``None``: nothing usable)."""
        if not isinstance(now_s, (int, float)) or not math.isfinite(now_s):
            self.stats.bad_time += 1
            return None
        try:
            mtype = str(msg.get_type())
            pairs = message_pairs(
                mtype,
                msg,
                aspd_error_scale=self.aspd_error_scale,
                raw_imu_scaled=self.raw_imu_scaled,
            )
            if pairs is None:
                self.stats.ignored_type += 1
                return None
            pairs = list(pairs) + self._residuals(mtype, msg, float(now_s))
        except (AttributeError, TypeError, ValueError, IndexError):
            self.stats.dropped_values += 1
            return None
        good = tuple((n, float(v)) for n, v in pairs if math.isfinite(v))
        self.stats.dropped_values += len(pairs) - len(good)
        if not good:
            return None
        self.stats.samples += 1
        return Sample(float(now_s), good, mtype)

    def _residuals(self, mtype: str, m: Any, now_s: float) -> list[tuple[str, float]]:
        if mtype == "ATTITUDE":
            self._att = (now_s, math.degrees(float(m.roll)), math.degrees(float(m.pitch)))
            self._yaw_deg = math.degrees(_num(getattr(m, "yaw", None)))
            return []
        if mtype == "NAV_CONTROLLER_OUTPUT" and self._att is not None:
            t_att, roll_deg, pitch_deg = self._att
            if abs(now_s - t_att) <= ATTITUDE_MAX_AGE_S:
                out = [
                    ("roll_error_deg", float(m.nav_roll) - roll_deg),
                    ("pitch_error_deg", float(m.nav_pitch) - pitch_deg),
                ]
                if hasattr(m, "nav_bearing"):  # NaN (bad bearing / yaw): dropped and counted
                    bearing = _num(m.nav_bearing)
                    out.append(("yaw_error_deg", wrap_deg(bearing - self._yaw_deg)))
                return out
        return []


def _num(v: Any) -> float:
    """``float(v)``, ``NaN`` if ``v`` is missing or not a number."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


@dataclass(frozen=True, eq=False)
class SampleSeries:
    """A flight's raw-rate samples as arrays.

    Attributes
    ----------
    t_s : array (n,)
        Sample times on the flight's clock (the same clock as ``Flight.t_s`` / ``onset_s``),
        ascending.
    x : array (n, len(CHANNELS))
        Values; ``NaN`` where a sample does not carry a channel.
    """

    t_s: FloatArray
    x: FloatArray
    channels: tuple[str, ...] = field(default=CHANNELS)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def samples(self) -> list[Sample]:
        """The rows as :class:`Sample` objects (only finite channels)."""
        out: list[Sample] = []
        for t, row in zip(self.t_s, self.x, strict=True):
            vals = tuple(
                (self.channels[j], float(v)) for j, v in enumerate(row) if math.isfinite(v)
            )
            out.append(Sample(float(t), vals, "alfa"))
        return out

    def rate_hz(self, channel: str) -> float:
        """Mean rate of the samples carrying ``channel`` (0 if fewer than two)."""
        col = self.x[:, self.channels.index(channel)]
        t = self.t_s[np.isfinite(col)]
        return 0.0 if t.size < 2 else float((t.size - 1) / max(t[-1] - t[0], 1e-9))


def series_from_rows(t_s: FloatArray, x: FloatArray) -> SampleSeries:
    """A :class:`SampleSeries` from unsorted rows (stable time sort; negative/NaN times dropped).

    Examples
    --------
    >>> x = np.full((2, len(CHANNELS)), np.nan)
    >>> s = series_from_rows(np.array([0.5, 0.1]), x)
    >>> s.t_s.tolist()
    [0.1, 0.5]
    """
    t = np.asarray(t_s, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(t) & (t >= 0)
    t, xx = t[ok], xx[ok]
    order = np.argsort(t, kind="stable")
    return SampleSeries(t[order], xx[order])


def wrap_deg(angle_deg: float) -> float:
    """An angle difference wrapped to [-180, 180) degrees (``NaN`` stays ``NaN``).

    Examples
    --------
    >>> wrap_deg(350.0), wrap_deg(-190.0), wrap_deg(180.0), wrap_deg(12.5)
    (-10.0, 170.0, -180.0, 12.5)
    """
    return (angle_deg + 180.0) % 360.0 - 180.0


def wrap_deg_array(angle_deg: FloatArray) -> FloatArray:
    """:func:`wrap_deg` over an array (``NaN`` stays ``NaN``).

    >>> wrap_deg_array(np.array([356.0, -344.1, np.nan])).round(1).tolist()
    [-4.0, 15.9, nan]
    """
    return np.asarray((np.asarray(angle_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0)


def unfill(x: FloatArray) -> FloatArray:
    """Undo a forward fill: a value equal to the previous row's (same column) becomes ``NaN``.

    ALFA's processed CSVs repeat each topic's last value on every 20-Hz row; the repeats are
    not measurements (IMU rows, for instance, change about 2.6 times a second there).

    Examples
    --------
    >>> unfill(np.array([[1.0], [1.0], [2.0], [np.nan], [2.0]])).ravel().tolist()
    [1.0, nan, 2.0, nan, 2.0]
    """
    out = np.array(x, dtype=np.float64, copy=True)
    if out.shape[0] > 1:
        same = out[1:] == x[:-1]
        out[1:][same] = np.nan
    return out


def widen(features: FloatArray) -> FloatArray:
    """Feature-ordered sample rows ``(n, len(FEATURES))`` -> channel rows (extras ``NaN``)."""
    out = np.full((features.shape[0], len(CHANNELS)), np.nan)
    out[:, : len(FEATURES)] = features
    return out
