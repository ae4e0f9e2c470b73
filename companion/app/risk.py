"""The leader's calibrated spread for ``[swarm] risk_q`` (which interval model it plans around).

``risk_q`` off (the default): no spread, the composers plan on the point forecasts. Otherwise the
spread is, in order: the ``[swarm] intervals`` file; the intervals the model file carries
(``Predictor.intervals``, written by ``Predictor.save(..., intervals=...)``); the shipped
``companion/data/intervals_default.json`` — fitted around the shipped ALFA predictor
(``prior_b5``) by ``tools.experiments prediction --ship`` (docs/calibration.md). A mock-domain
model without its own intervals therefore plans with the ALFA spread; the companion says so.
"""

from __future__ import annotations

from companion.config import ConfigError, SwarmConfig
from companion.predict.intervals import IntervalError, IntervalModel, load_intervals
from companion.predict.predictor import Predictor


def risk_spread(cfg: SwarmConfig, predictor: Predictor) -> tuple[IntervalModel | None, str]:
    """The spread the leader plans around and where it came from (``(None, "")`` when off);
    :class:`ConfigError` (one line) if the interval file cannot be read."""
    if cfg.risk_q is None:
        return None, ""
    if cfg.intervals is not None:
        where = str(cfg.intervals)
    elif predictor.intervals is not None:
        return predictor.intervals, "the model file's own intervals"
    else:
        where = "the shipped intervals_default.json (ALFA, prior_b5)"
    try:
        return load_intervals(cfg.intervals), where
    except IntervalError as exc:
        raise ConfigError(f"swarm.intervals: {exc}") from None
