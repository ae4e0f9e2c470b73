"""The online detector: causal, latched, rate-independent, bad input dropped and counted."""

from __future__ import annotations

import math
import random

import pytest

from companion.detect.core import DetectorConfig, OnlineDetector
from companion.detect.metrics import score_alarms
from companion.detect.rls import RlsPair
from companion.features.samples import Sample

CFG = DetectorConfig(channels=("aspd_error_m_s",), k_z=2.0, h_z_s=2.0, warmup_s=10.0)


def _run(rate_hz: float, shift_at_s: float, shift: float, seed: int = 0) -> float | None:
    rng = random.Random(seed)
    det = OnlineDetector(CFG)
    n = int(60 * rate_hz)
    for i in range(n):
        t = i / rate_hz
        v = rng.gauss(0.0, 1.0) + (shift if t >= shift_at_s else 0.0)
        if det.feed({"aspd_error_m_s": v}, t) is not None:
            return t
    return None


def test_no_alarm_on_stationary_noise_and_alarm_after_a_step() -> None:
    assert _run(20.0, math.inf, 0.0) is None
    alarm = _run(20.0, 40.0, 8.0)
    assert alarm is not None and 40.0 <= alarm < 41.0


def test_delay_does_not_depend_on_the_sample_rate() -> None:
    fast = _run(50.0, 40.0, 5.0)
    slow = _run(5.0, 40.0, 5.0)
    assert fast is not None and slow is not None
    assert abs(fast - slow) < 0.5  # time-integrated CUSUM: the same z·s at any rate


def test_scale_free_the_same_settings_fire_in_any_unit() -> None:
    def run(scale: float) -> float | None:
        rng = random.Random(1)
        det = OnlineDetector(CFG)
        for i in range(1200):
            t = i * 0.05
            v = scale * (rng.gauss(0.0, 1.0) + (6.0 if t >= 30.0 else 0.0))
            if det.feed({"aspd_error_m_s": v}, t):
                return t
        return None

    assert run(1.0) == run(1000.0) == run(0.001)


def test_latched_and_reset() -> None:
    det = OnlineDetector(CFG)
    for i in range(200):
        det.feed({"aspd_error_m_s": 0.1 * (-1) ** i}, i * 0.1)
    first = det.feed({"aspd_error_m_s": 50.0}, 20.0)
    assert first is not None and first.channels == ("aspd_error_m_s",)
    assert det.feed({"aspd_error_m_s": 50.0}, 20.1) is None  # latched
    assert det.detection == first
    det.reset()
    assert det.detection is None and det.score == 0.0


def test_bad_input_is_dropped_and_counted_never_raises() -> None:
    det = OnlineDetector(CFG)
    assert det.feed({"aspd_error_m_s": 1.0}, math.nan) is None
    det.feed({"aspd_error_m_s": 1.0}, 5.0)
    assert det.feed({"aspd_error_m_s": 1.0}, 4.0) is None  # time going back
    det.feed({"aspd_error_m_s": math.inf, "other": 3.0}, 6.0)
    det.feed({"aspd_error_m_s": "x"}, 7.0)  # type: ignore[dict-item]
    assert det.stats.dropped == 3 and det.stats.late == 1


def test_constant_channel_is_not_watched() -> None:
    det = OnlineDetector(DetectorConfig(channels=("roll_error_deg",), warmup_s=5.0, h_z_s=1.0))
    for i in range(100):
        det.feed({"roll_error_deg": 1e-7 * (i % 2)}, i * 0.1)
    assert det.feed({"roll_error_deg": 1e-5}, 10.1) is None  # rounding noise, no alarm


def test_sample_objects_are_accepted() -> None:
    det = OnlineDetector(CFG)
    for i in range(200):
        det.feed(Sample(i * 0.1, (("aspd_error_m_s", 0.1 * (-1) ** i),), "NAV"), i * 0.1)
    assert det.feed(Sample(20.0, (("aspd_error_m_s", 40.0),)), 20.0) is not None


def test_config_is_validated() -> None:
    with pytest.raises(ValueError, match="channels"):
        DetectorConfig(channels=())
    with pytest.raises(ValueError, match="h_z_s"):
        DetectorConfig(h_z_s=0.0)
    with pytest.raises(ValueError, match="model channel"):
        DetectorConfig(channels=("rls:nope",))


def test_rls_pair_residual_flags_a_broken_input_output_relation() -> None:
    pair = RlsPair("ang_vel_x_rad_s", ("roll_error_deg",), tau_s=20.0)
    rng = random.Random(0)
    res: list[tuple[float, float]] = []
    y = 0.0
    for i in range(600):
        t = i * 0.05
        u = math.sin(t)
        y = 0.5 * y + (1.0 * u if t < 25.0 else 0.0) + rng.gauss(0.0, 0.01)  # stuck aileron
        r = pair.step({"roll_error_deg": u, "ang_vel_x_rad_s": y}, t)
        if r is not None:
            res.append((t, abs(r)))
    before = max(r for t, r in res if 10.0 <= t < 25.0)
    after = max(r for t, r in res if 25.0 <= t < 27.0)
    assert after > 3.0 * before


def test_score_definitions() -> None:
    s = score_alarms([(10.0, 12.0), (10.0, 8.0), (10.0, None), (None, None), (None, 3.0)])
    assert (s.tp, s.fp, s.fn, s.tn) == (1, 2, 2, 1)
    assert s.delay_mean_s == 2.0 and s.precision == pytest.approx(1 / 3)
