"""``replay --predict``: the companion's feature pipeline and shipped predictor over a flight.

The replay only needs :class:`FlightPredictor`; :func:`load_companion_predictor` adapts the
companion's ``companion.features.window.FeatureWindow`` (MAVLink messages -> 1-s feature vectors)
and ``companion.predict.predictor.load_default_predictor()`` to it. The companion (and torch) is
imported only when ``--predict`` is asked for.

Each prediction is checked against the model's training domain (:class:`Domain`): the window's
RMS z-score (``Predictor.feature_distance_z``) above ``names.OOD_WARN_Z``, or a vehicle not
flying (horizontal speed below the companion's cruise speed), makes it ``in_domain=False``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from companion.mavlink.dialect import decode_frame
from groundlink.tlog import Frame

AUTOPILOT_COMPID = 1
"""Only the autopilot's messages (component 1) feed a vehicle's feature window."""


class PredictUnavailableError(RuntimeError):
    """The companion's pipeline or its shipped model cannot be loaded."""


@dataclass(frozen=True)
class PredictionPoint:
    """One prediction for one vehicle at one second of the flight."""

    sysid: int
    t_s: float
    """Seconds since the start of the log."""
    ttf_s: float
    uptime_s: float
    ood_z: float | None = None
    """Distance of the window from the model's training data (RMS z-score; ``inf`` when none of
    the model's features is measured; ``None`` when not computed)."""
    in_domain: bool | None = None
    """``False`` when the telemetry is outside the model's domain (see :class:`Domain`)."""
    reason: str = ""
    """Why the prediction is outside the domain ("" inside it)."""


@dataclass(frozen=True)
class Domain:
    """Is a window inside the model's training domain? ``(ood_z, in_domain, reason)``.

    Parameters
    ----------
    distance
        Window -> RMS z-score (``Predictor.feature_distance_z``).
    warn_z
        Distances above this are outside the domain (``companion.mavlink.names.OOD_WARN_Z``).
    speed
        Optional window -> horizontal speed (m/s) of its last vector (``None`` if unknown).
    min_speed_m_s
        Below it the vehicle is not flying a cruise, where the companion never predicts
        (``companion.app.learning.CRUISE_MIN_SPEED_M_S``).
    """

    distance: Callable[[Sequence[Any]], float]
    warn_z: float
    speed: Callable[[Sequence[Any]], float | None] | None = None
    min_speed_m_s: float = 0.0

    def check(self, window: Sequence[Any]) -> tuple[float, bool, str]:
        """``(ood_z, in_domain, reason)`` of ``window`` (oldest first)."""
        z = float(self.distance(window))
        if not math.isfinite(z):
            return z, False, "none of the model's features is measured"
        if z > self.warn_z:
            return z, False, "far from the training data"
        if self.speed is not None:
            v = self.speed(window)
            if v is not None and v < self.min_speed_m_s:
                return (
                    z,
                    False,
                    (
                        f"not flying: horizontal speed below {self.min_speed_m_s:g} m/s, "
                        "where the model has no training data"
                    ),
                )
        return z, True, ""


class FlightPredictor(Protocol):
    """What the replay calls: frames in, predictions out (sans-IO, time passed in)."""

    def feed(self, frame: Frame, now_s: float) -> list[PredictionPoint]:
        """Fold one frame seen at ``now_s``; return predictions for completed seconds."""
        ...

    def finish(self) -> list[PredictionPoint]:
        """Predictions for the last, partial second."""
        ...


class WindowPredictor:
    """A :class:`FlightPredictor` from a feature-window factory and a window -> (ttf, uptime) model.

    Parameters
    ----------
    make_window
        Builds one feature window per vehicle; it must offer ``add(msg, now_s) -> vectors`` and
        ``flush() -> vectors`` (vectors have ``t_s``).
    predict
        Maps the recent vectors (oldest first) to ``(ttf_s, uptime_s)``.
    history_n
        How many recent vectors to pass to ``predict``.
    origin_s
        Time 0 of the reported ``t_s`` (default: the first frame's time).
    domain
        Optional check of each window against the model's training domain (fills
        :attr:`PredictionPoint.ood_z`, ``in_domain`` and ``reason``).
    """

    def __init__(
        self,
        make_window: Callable[[], Any],
        predict: Callable[[Sequence[Any]], tuple[float, float]],
        *,
        history_n: int = 10,
        origin_s: float | None = None,
        domain: Domain | None = None,
    ) -> None:
        self._make_window = make_window
        self._predict = predict
        self._history_n = history_n
        self._origin_s = origin_s
        self._domain = domain
        self._windows: dict[int, Any] = {}
        self._history: dict[int, list[Any]] = {}
        self.errors = 0

    def feed(self, frame: Frame, now_s: float) -> list[PredictionPoint]:
        """See :meth:`FlightPredictor.feed`."""
        if self._origin_s is None:
            self._origin_s = now_s
        if frame.compid != AUTOPILOT_COMPID:
            return []
        window = self._windows.get(frame.sysid)
        if window is None:
            window = self._windows[frame.sysid] = self._make_window()
        try:
            msg = decode_frame(frame.raw)
            vectors = window.add(msg, now_s)
        except Exception:
            self.errors += 1
            return []
        return self._points(frame.sysid, vectors, now_s)

    def finish(self) -> list[PredictionPoint]:
        """See :meth:`FlightPredictor.finish`."""
        out: list[PredictionPoint] = []
        for sysid, window in self._windows.items():
            try:
                vectors = window.flush()
            except Exception:
                self.errors += 1
                continue
            out.extend(self._points(sysid, vectors, None))
        return out

    def _points(
        self, sysid: int, vectors: Sequence[Any], now_s: float | None
    ) -> list[PredictionPoint]:
        out: list[PredictionPoint] = []
        history = self._history.setdefault(sysid, [])
        window = self._windows[sysid]
        for vec in vectors:
            history.append(vec)
            del history[: -self._history_n]
            recent = list(history)
            try:
                ttf, uptime = self._predict(recent)
                ood_z, in_domain, reason = (
                    self._domain.check(recent) if self._domain is not None else (None, None, "")
                )
            except Exception:
                self.errors += 1
                continue
            origin = getattr(window, "origin_s", None)
            t_abs = (origin + float(vec.t_s)) if origin is not None else now_s
            base = self._origin_s if self._origin_s is not None else 0.0
            t_s = (t_abs - base) if t_abs is not None else float(vec.t_s)
            out.append(
                PredictionPoint(
                    sysid, round(t_s, 3), float(ttf), float(uptime), ood_z, in_domain, reason
                )
            )
        return out


def load_companion_predictor() -> FlightPredictor:
    """The companion's MAVLink feature window + its shipped default predictor.

    Raises
    ------
    PredictUnavailableError
        If ``companion.features`` / ``companion.predict.predictor`` or the shipped model
        is missing.
    """
    try:
        window_mod = importlib.import_module("companion.features.window")
        vectors = importlib.import_module("companion.features.vectors")
        predictor_mod = importlib.import_module("companion.predict.predictor")
    except ImportError as exc:
        raise PredictUnavailableError(f"--predict needs the companion package: {exc}") from exc
    try:
        model = predictor_mod.load_default_predictor()
    except Exception as exc:
        msg = f"--predict: cannot load the shipped predictor: {exc}"
        raise PredictUnavailableError(msg) from exc
    history_n = int(getattr(predictor_mod, "WINDOW_N", 10))
    gcs_names = importlib.import_module("companion.mavlink.names")
    learning = importlib.import_module("companion.app.learning")
    i_n, i_e = vectors.IDX["vel_n_m_s"], vectors.IDX["vel_e_m_s"]

    def predict(window: Sequence[Any]) -> tuple[float, float]:
        p = model.predict(window)
        return float(p.ttf_s), float(p.uptime_s)

    def speed(window: Sequence[Any]) -> float | None:
        values = window[-1].values
        v = math.hypot(values[i_n], values[i_e])
        return v if math.isfinite(v) else None

    domain = Domain(
        model.feature_distance_z,
        float(gcs_names.OOD_WARN_Z),
        speed,
        float(learning.CRUISE_MIN_SPEED_M_S),
    )
    return WindowPredictor(window_mod.FeatureWindow, predict, history_n=history_n, domain=domain)
