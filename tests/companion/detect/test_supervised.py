"""The supervised (logit) detector on tiny synthetic flights: fit, detect, online == offline."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.detect.core import DetectorConfig, OnlineDetector
from companion.detect.features import BASE_CHANNELS, FEATURE_SETS, FeatureTracker
from companion.detect.logit import LogitModel, fit_logistic
from companion.detect.offline import alarm_time_s, fit_detector
from companion.detect.supervised import feature_trace, first_crossings, fit_model, select_rule
from companion.detect.trees import TreeModel
from companion.features.samples import CH_IDX, CHANNELS
from companion.features.vectors import Flight
from tests.companion.detect.synthetic import synthetic_flight


@pytest.fixture
def small_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    """One feature set and one label window: the selection machinery, a quarter of the time."""
    monkeypatch.setattr("companion.detect.supervised.SETS", ("A",))
    monkeypatch.setattr("companion.detect.supervised.W_GRID", (10.0,))


def _flight(seed: int, onset_s: float | None, fault: str = "engine") -> Flight:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 70.0, 0.1)
    x = np.full((t.size, len(CHANNELS)), np.nan)
    aspd = rng.normal(0.0, 0.3, t.size)
    if onset_s is not None:
        aspd += np.where(t >= onset_s, 3.0, 0.0)
    x[:, CH_IDX["aspd_error_m_s"]] = aspd
    x[:, CH_IDX["roll_error_deg"]] = rng.normal(0.0, 2.0, t.size)
    x[::4, CH_IDX["ang_vel_x_rad_s"]] = rng.normal(0.0, 0.1, x[::4].shape[0])  # 2.5 Hz
    return synthetic_flight(seed, fault, onset_s, t, x)


@pytest.mark.usefixtures("small_grid")
def test_logit_family_learns_on_training_flights_and_detects_unseen_ones() -> None:
    train = [_flight(i, 40.0 + i) for i in range(6)] + [_flight(10 + i, None) for i in range(3)]
    cfg = fit_detector(train, seed=0, family="logit")
    assert cfg.model is not None and cfg.model.feature_set in FEATURE_SETS
    alarm = alarm_time_s(_flight(99, 45.0), cfg)
    assert alarm is not None and 45.0 <= alarm < 48.0
    assert alarm_time_s(_flight(98, None), cfg) is None


@pytest.mark.usefixtures("small_grid")
def test_the_online_detector_alarms_where_the_offline_trace_says() -> None:
    train = [_flight(i, 40.0 + i) for i in range(6)] + [_flight(10 + i, None) for i in range(3)]
    cfg = fit_detector(train, seed=1, family="logit")
    m = cfg.model
    assert isinstance(m, LogitModel)
    for f in (_flight(97, 50.0), _flight(96, 35.0)):
        tr = feature_trace(f)
        offline = first_crossings(tr.t_s, m.log_odds_rows(tr.x))[(m.allowance, m.threshold)]
        assert alarm_time_s(f, cfg) == offline


def test_bad_input_is_dropped_and_counted_not_raised() -> None:
    m = LogitModel(("lvl:aspd_error_m_s",), (0.0,), (1.0,), (1.0,), -2.0, 0.0, 1.0)
    det = OnlineDetector(DetectorConfig(channels=("aspd_error_m_s",), warmup_s=1.0, model=m))
    assert det.feed({"aspd_error_m_s": math.nan}, 0.0) is None
    assert det.feed({"aspd_error_m_s": 0.0}, math.inf) is None
    det.feed({"aspd_error_m_s": 0.0}, 1.0)
    assert det.feed({"aspd_error_m_s": 0.0}, 0.5) is None
    assert det.stats.dropped == 2 and det.stats.late == 1


def test_features_do_not_depend_on_the_sample_rate() -> None:
    out = []
    for dt in (0.05, 0.4):
        tr = FeatureTracker(warmup_s=5.0)
        t = 0.0
        while t < 30.0:
            tr.update({"aspd_error_m_s": 0.0 if t < 20.0 else 2.0}, t)
            t = round(t + dt, 6)
        out.append(tr.values())
    i = list(FEATURE_SETS["C"]).index("lvl:aspd_error_m_s")
    assert out[0][i] == pytest.approx(out[1][i], abs=0.05)


def test_logistic_regression_and_the_selection_rule() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(300, 1))
    w, _ = fit_logistic(x, (x[:, 0] > 0).astype(float), lam=1.0)
    assert w[0] > 2.0
    # precision >= 0.9 feasible: the highest recall - 0.02 delay among them; else best F1
    assert select_rule([(0.9, 0.8, 0.9, 1.0), (0.6, 0.95, 0.7, 1.0)]) == 1
    assert select_rule([(0.9, 0.8, 0.85, 1.0), (0.6, 0.5, 0.55, 1.0)]) == 0


def test_boosted_trees_run_online_as_offline() -> None:
    train = [_flight(i, 40.0 + i) for i in range(6)] + [_flight(10 + i, None) for i in range(3)]
    m = fit_model(train, "A", 10.0, "trees")
    assert isinstance(m, TreeModel)
    m = replace(m, allowance=0.0, threshold=0.5)
    cfg = DetectorConfig(channels=BASE_CHANNELS, warmup_s=25.0, model=m)
    f = _flight(95, 50.0)
    tr = feature_trace(f)
    offline = first_crossings(tr.t_s, m.log_odds_rows(tr.x))[(0.0, 0.5)]
    alarm = alarm_time_s(f, cfg)
    assert alarm == offline and alarm is not None and alarm >= 50.0
    assert alarm_time_s(_flight(94, None), cfg) is None


@pytest.mark.usefixtures("small_grid")
def test_the_select_family_chooses_a_family_inside_the_training_flights() -> None:
    train = [_flight(i, 40.0 + i) for i in range(6)] + [_flight(10 + i, None) for i in range(3)]
    cfg = fit_detector(train, seed=0, family="select")
    alarm = alarm_time_s(_flight(93, 45.0), cfg)
    assert alarm is not None and 45.0 <= alarm < 48.0
    assert alarm_time_s(_flight(92, None), cfg) is None
    with pytest.raises(ValueError, match="unknown detector family"):
        fit_detector(train, family="nope")
