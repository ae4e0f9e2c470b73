"""Planning against a pessimistic quantile of the predicted failure (``--risk Q``).

A point forecast says "drone 3 fails in 120 s, then consumes 1.6x". A calibrated spread
(:class:`ForecastSpread`, e.g. :class:`companion.predict.intervals.IntervalModel`) says how the
*true* failure is distributed around such a forecast. :class:`RiskComposer` wraps any composer
and hands it, instead of the point forecast, the forecast at risk level ``q``: the ``q``-quantile
of the time to failure (``q = 0.1``: the failure comes this early or earlier with probability
10 %) and the multiplier at the ``q``-quantile of the uptime (a short uptime is a high
multiplier). ``q = 0.5`` plans on the median. Without a wrapper (``risk_q=None``) the composers
plan on the point forecast, exactly as before.

A forecast with ``ttf_s == 0`` (a failure in progress, observed) is passed unchanged: it is not
a prediction any more. The wrapper is a pure function of ``(state, predictions)`` like every
composer, so the live leader and the offline simulator still take the same decisions.

Examples
--------
>>> from companion.core.forecast import FailureForecast
>>> class Shift:  # a toy spread: the truth is uniform within ±50 s, multiplier exact
...     def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
...         return max(0.0, ttf_s + 100.0 * (q - 0.5))
...     def multiplier_quantile(self, multiplier: float, q: float) -> float:
...         return multiplier
>>> pessimistic_forecast(FailureForecast(1, 120.0, 1.5, 0.0), 0.1, Shift()).ttf_s
80.0
>>> pessimistic_forecast(FailureForecast(1, 0.0, 1.5, 0.0), 0.1, Shift()).ttf_s
0.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

from companion.core.compose.base import Composer, Leg, MissionState
from companion.core.forecast import FailureForecast


class ForecastSpread(Protocol):
    """How the truth is distributed around a point forecast (quantile functions)."""

    def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
        """Quantile ``q`` of the true time to failure given a predicted ``ttf_s`` (>= 0)."""
        ...

    def multiplier_quantile(self, multiplier: float, q: float) -> float:
        """The consumption multiplier at the uptime's quantile ``q`` (>= 1; low ``q``: high)."""
        ...


@dataclass(frozen=True)
class ScaledSpread:
    """``spread`` with every deviation from the point forecast multiplied by ``scale`` (a
    sensitivity knob: ``scale = 2`` is a predictor twice as wrong, in the same shape).

    >>> class Flat:
    ...     def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
    ...         return ttf_s + 10.0 * (q - 0.5)
    ...     def multiplier_quantile(self, multiplier: float, q: float) -> float:
    ...         return multiplier * 1.1 if q < 0.5 else multiplier
    >>> s = ScaledSpread(Flat(), 3.0)
    >>> s.ttf_quantile_s(100.0, 0.0), round(s.multiplier_quantile(1.5, 0.1), 4)
    (85.0, 1.9965)
    """

    spread: ForecastSpread
    scale: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale >= 0.0):
            raise ValueError(f"spread scale must be a finite number >= 0, got {self.scale}")

    def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
        """The inner quantile's deviation from ``ttf_s``, scaled (>= 0)."""
        return max(0.0, ttf_s + self.scale * (self.spread.ttf_quantile_s(ttf_s, q) - ttf_s))

    def multiplier_quantile(self, multiplier: float, q: float) -> float:
        """The inner quantile's ratio to ``multiplier``, raised to ``scale`` (>= 1)."""
        ratio = self.spread.multiplier_quantile(multiplier, q) / multiplier
        return max(1.0, multiplier * float(ratio**self.scale))


def validate_risk_q(q: float) -> float:
    """``q`` if it is a usable risk level (0 < q < 1), else ``ValueError`` with one line.

    >>> validate_risk_q(0.1)
    0.1
    """
    if not (isinstance(q, int | float) and math.isfinite(q) and 0.0 < q < 1.0):
        raise ValueError(f"risk level must be a number strictly between 0 and 1, got {q!r}")
    return float(q)


def pessimistic_forecast(f: FailureForecast, q: float, spread: ForecastSpread) -> FailureForecast:
    """The forecast at risk level ``q`` (see the module docstring)."""
    if f.ttf_s <= 0.0:
        return f
    return replace(
        f,
        ttf_s=max(0.0, spread.ttf_quantile_s(f.ttf_s, q)),
        multiplier=max(1.0, spread.multiplier_quantile(f.multiplier, q)),
    )


class RiskComposer:
    """Any composer, planning against the ``q``-quantile of each forecast."""

    def __init__(self, inner: Composer, q: float, spread: ForecastSpread) -> None:
        self.inner = inner
        self.q = validate_risk_q(q)
        self.spread = spread
        self.name: str = inner.name

    def adjust(
        self, predictions: Sequence[FailureForecast | None]
    ) -> tuple[FailureForecast | None, ...]:
        """The pessimistic forecasts the inner composer sees."""
        return tuple(
            None if p is None else pessimistic_forecast(p, self.q, self.spread) for p in predictions
        )

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        """The inner composer's leg under the pessimistic forecasts."""
        return self.inner.next_leg(state, self.adjust(predictions))


def with_risk(composer: Composer, q: float | None, spread: ForecastSpread | None) -> Composer:
    """``composer`` itself when ``q`` is None (point forecasts), else a :class:`RiskComposer`;
    ``ValueError`` if ``q`` is given without a spread or out of range."""
    if q is None:
        return composer
    if spread is None:
        raise ValueError("a risk level needs a calibrated spread (interval model)")
    return RiskComposer(composer, q, spread)
