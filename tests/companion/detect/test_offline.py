"""fit_detector / alarm_time_s on synthetic flights (tiny, fast)."""

from __future__ import annotations

import numpy as np

from companion.detect.offline import alarm_time_s, fit_detector, flight_series
from companion.features.samples import CH_IDX, CHANNELS
from companion.features.vectors import Flight
from tests.companion.detect.synthetic import synthetic_flight


def _flight(seed: int, onset_s: float | None, fault: str = "engine") -> Flight:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 80.0, 0.1)
    x = np.full((t.size, len(CHANNELS)), np.nan)
    aspd = rng.normal(0.0, 0.3, t.size)
    if onset_s is not None:
        aspd += np.where(t >= onset_s, 3.0, 0.0)
    x[:, CH_IDX["aspd_error_m_s"]] = aspd
    x[:, CH_IDX["roll_error_deg"]] = rng.normal(0.0, 2.0, t.size)
    return synthetic_flight(seed, fault, onset_s, t, x, duration_s=80)


def test_fit_on_training_flights_then_detect_unseen_ones_after_their_onset() -> None:
    train = [_flight(i, 50.0 + i) for i in range(4)] + [_flight(10 + i, None) for i in range(2)]
    cfg = fit_detector(train, seed=0)
    assert "aspd_error_m_s" in cfg.channels
    test_fail, test_ok = _flight(99, 55.0), _flight(98, None)
    alarm = alarm_time_s(test_fail, cfg)
    assert alarm is not None and 55.0 <= alarm < 57.0
    assert alarm_time_s(test_ok, cfg) is None
    assert dict(cfg.hints).get(next(c for c in cfg.channels if c.endswith("aspd_error_m_s"))) in (
        None,
        "engine",
    )


def test_flight_without_samples_falls_back_to_its_1s_vectors() -> None:
    f = _flight(1, 50.0)
    bare = Flight(f.name, f.fault, f.t_s, f.x, f.duration_s, f.onset_s)
    s = flight_series(bare)
    assert len(s) == bare.t_s.size and s.x.shape[1] == len(CHANNELS)
