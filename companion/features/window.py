"""The pure feature window: MAVLink messages -> 1-s :class:`FeatureVector` objects (sans-IO).

Usage::

    win = FeatureWindow(origin_s=takeoff_s)    # default origin: the first message's time
    for msg, now_s in messages:                # pymavlink message objects, now_s in seconds
        for vec in win.add(msg, now_s):        # 0 or more vectors per call
            recent.append(vec)                 # e.g. predictor.predict(recent) -> ttf_s
    tail = win.flush()                         # the last, partial second (optional)

``add`` never raises for bad input: unknown message types are ignored, out-of-range or sentinel
values are dropped, messages older than the current second are dropped; every case is counted in
``win.stats``. ``tick(now_s)`` emits the completed second when no message arrives. Time is passed
in (``now_s``), never read from a clock: live callers pass a monotonic clock, tlog replays the
tlog timestamp. Which message field becomes which feature is tabled in
:mod:`companion.features.vectors`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.features.vectors import (
    ASPD_ERROR_SCALE,
    G_M_S2,
    IDX,
    N_FEATURES,
    WINDOW_S,
    FeatureVector,
)
from companion.mavlink.decode import sys_status

_IMU_PRIORITY = {
    "HIGHRES_IMU": 0,
    "SCALED_IMU": 1,
    "RAW_IMU": 2,
    "SCALED_IMU2": 3,
    "SCALED_IMU3": 4,
}


@dataclass
class WindowStats:
    """Counters of a :class:`FeatureWindow` (all monotonically increasing)."""

    accepted: int = 0
    ignored_type: int = 0
    dropped_values: int = 0
    late: int = 0
    bad_time: int = 0
    emitted: int = 0
    empty_seconds: int = 0


class FeatureWindow:
    """Incremental MAVLink -> 1-s :class:`FeatureVector` merger (sans-IO, no clock).

    Parameters
    ----------
    origin_s : float, optional
        Time 0 of the windows; default the ``now_s`` of the first accepted message.
    window_s : float
        Window length (1 s, the paper's range merge).
    aspd_error_scale : float
        Multiplier turning NAV_CONTROLLER_OUTPUT.aspd_error into m/s (ArduPlane: cm/s -> 0.01).
    raw_imu_scaled : bool
        Treat RAW_IMU as ArduPilot-scaled (mG, mgauss); ``False`` ignores RAW_IMU (PX4 raw ADC).
    """

    def __init__(
        self,
        *,
        origin_s: float | None = None,
        window_s: float = WINDOW_S,
        aspd_error_scale: float = ASPD_ERROR_SCALE,
        raw_imu_scaled: bool = True,
    ) -> None:
        if not window_s > 0:
            raise ValueError("window_s must be positive")
        self.window_s = float(window_s)
        self.origin_s = origin_s
        self.aspd_error_scale = aspd_error_scale
        self.raw_imu_scaled = raw_imu_scaled
        self.stats = WindowStats()
        self._k: int | None = None
        self._sum = np.zeros((5, N_FEATURES))
        self._cnt = np.zeros((5, N_FEATURES))
        self._n = 0

    # -- public -------------------------------------------------------------------------------
    def add(self, msg: Any, now_s: float) -> list[FeatureVector]:
        """Merge one message received at ``now_s``; return the vectors of completed seconds."""
        if not isinstance(now_s, (int, float)) or not math.isfinite(now_s):
            self.stats.bad_time += 1
            return []
        try:
            mtype = str(msg.get_type())
        except Exception:
            self.stats.ignored_type += 1
            return []
        try:
            pairs = self._extract(mtype, msg)
        except (AttributeError, TypeError, ValueError, IndexError):
            self.stats.dropped_values += 1
            return []
        if pairs is None:
            self.stats.ignored_type += 1
            return self.tick(now_s) if self._k is not None else []
        if self.origin_s is None:
            self.origin_s = float(now_s)
        out = self.tick(now_s)
        k = self._index(now_s)
        if k < 0 or (self._k is not None and k < self._k):
            self.stats.late += 1
            return out
        if self._k is None:
            self._k = k
        prio = _IMU_PRIORITY.get(mtype, 0)
        used = False
        for feat, value in pairs:
            if not math.isfinite(value):
                self.stats.dropped_values += 1
                continue
            self._sum[prio, IDX[feat]] += value
            self._cnt[prio, IDX[feat]] += 1
            used = True
        if used:
            self._n += 1
            self.stats.accepted += 1
        return out

    def tick(self, now_s: float) -> list[FeatureVector]:
        """Emit the current second if ``now_s`` is past its end (call on a timer when idle)."""
        if self._k is None or self.origin_s is None or not math.isfinite(now_s):
            return []
        k = self._index(now_s)
        if k <= self._k:
            return []
        out = self._emit()
        self.stats.empty_seconds += max(0, k - self._k - 1)
        self._k = k
        return out

    def flush(self) -> list[FeatureVector]:
        """Emit the current, possibly partial, second (end of a log)."""
        if self._k is None:
            return []
        out = self._emit()
        self._k += 1
        return out

    # -- internals ----------------------------------------------------------------------------
    def _index(self, now_s: float) -> int:
        assert self.origin_s is not None
        return math.floor((float(now_s) - self.origin_s) / self.window_s)

    def _emit(self) -> list[FeatureVector]:
        assert self._k is not None
        if self._n == 0:
            return []
        values = np.full(N_FEATURES, np.nan)
        for f in range(N_FEATURES):
            for p in range(self._cnt.shape[0]):
                if self._cnt[p, f] > 0:
                    values[f] = self._sum[p, f] / self._cnt[p, f]
                    break
        vec = FeatureVector((self._k + 1) * self.window_s, tuple(float(v) for v in values), self._n)
        self._sum[:] = 0.0
        self._cnt[:] = 0.0
        self._n = 0
        self.stats.emitted += 1
        return [vec]

    def _extract(self, mtype: str, m: Any) -> list[tuple[str, float]] | None:
        """(feature, value) pairs of one message, or ``None`` for a type we do not use."""
        return message_pairs(
            mtype, m, aspd_error_scale=self.aspd_error_scale, raw_imu_scaled=self.raw_imu_scaled
        )


def message_pairs(
    mtype: str,
    m: Any,
    *,
    aspd_error_scale: float = ASPD_ERROR_SCALE,
    raw_imu_scaled: bool = True,
) -> list[tuple[str, float]] | None:
    """(feature, value) pairs of one MAVLink message, or ``None`` for a type the features
    do not use (the one mapping of :mod:`companion.features.vectors`, shared by the 1-s
    :class:`FeatureWindow` and the per-message :mod:`companion.features.samples`)."""
    if mtype == "LOCAL_POSITION_NED":
        return [("vel_n_m_s", m.vx), ("vel_e_m_s", m.vy), ("vel_d_m_s", m.vz)]
    if mtype == "ATTITUDE":
        return [
            ("ang_vel_x_rad_s", m.rollspeed),
            ("ang_vel_y_rad_s", m.pitchspeed),
            ("ang_vel_z_rad_s", m.yawspeed),
        ]
    if mtype == "HIGHRES_IMU":
        return [
            ("lin_acc_x_m_s2", m.xacc),
            ("lin_acc_y_m_s2", m.yacc),
            ("lin_acc_z_m_s2", m.zacc),
            ("mag_x_gauss", m.xmag),
            ("mag_y_gauss", m.ymag),
            ("mag_z_gauss", m.zmag),
        ]
    if mtype in ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3") or (
        mtype == "RAW_IMU" and raw_imu_scaled
    ):
        a = G_M_S2 / 1000.0
        return [
            ("lin_acc_x_m_s2", m.xacc * a),
            ("lin_acc_y_m_s2", m.yacc * a),
            ("lin_acc_z_m_s2", m.zacc * a),
            ("mag_x_gauss", m.xmag / 1000.0),
            ("mag_y_gauss", m.ymag / 1000.0),
            ("mag_z_gauss", m.zmag / 1000.0),
        ]
    if mtype == "SCALED_PRESSURE":
        return [("pressure_pa", m.press_abs * 100.0), ("temperature_c", m.temperature / 100.0)]
    if mtype == "NAV_CONTROLLER_OUTPUT":
        return [
            ("alt_error_m", m.alt_error),
            ("aspd_error_m_s", m.aspd_error * aspd_error_scale),
            ("xtrack_error_m", m.xtrack_error),
            ("wp_dist_m", float(m.wp_dist)),
        ]
    if mtype == "SYS_STATUS":
        out: list[tuple[str, float]] = []
        bat = sys_status(m).battery  # the one unknown-value rule (negative current: charging)
        if bat.voltage_v is not None:
            out.append(("battery_voltage_v", bat.voltage_v))
        if bat.current_a is not None:
            out.append(("battery_current_a", bat.current_a))
        if bat.remaining_pct is not None and bat.remaining_pct <= 100.0:
            out.append(("battery_remaining_pct", bat.remaining_pct))
        return out
    if mtype == "BATTERY_STATUS":
        out = []
        if m.energy_consumed >= 0:
            out.append(("energy_consumed_j", m.energy_consumed * 100.0))
        return out
    return None


def vectors_from_messages(
    messages: Iterable[tuple[Any, float]], **kwargs: Any
) -> tuple[list[FeatureVector], WindowStats]:
    """Run a :class:`FeatureWindow` over ``(message, now_s)`` pairs (a tlog replay) and flush."""
    win = FeatureWindow(**kwargs)
    out: list[FeatureVector] = []
    for msg, now_s in messages:
        out.extend(win.add(msg, now_s))
    out.extend(win.flush())
    return out, win.stats
