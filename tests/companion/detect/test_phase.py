"""Round 3 detectors (phase features, commanded-descent gate, engine/surface heads) on tiny
synthetic flights: the features mean what they say, the gate drains, online == offline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.detect.core import DetectorConfig, OnlineDetector
from companion.detect.features import CLIMB_CMD, FEATURE_INDEX, FeatureTracker
from companion.detect.heads import HeadsModel, gate_mask
from companion.detect.logit import LogitModel
from companion.detect.offline import alarm_time_s, fit_detector
from companion.detect.phase import build_config, candidates
from companion.detect.supervised import feature_trace, first_crossings
from companion.features.samples import CH_IDX, CHANNELS
from companion.features.vectors import Flight
from tests.companion.detect.synthetic import synthetic_flight


@pytest.fixture
def small_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    """One feature set and one label window: the selection machinery in a fraction of the time."""
    monkeypatch.setattr("companion.detect.phase.SETS", ("P",))
    monkeypatch.setattr("companion.detect.phase.W_GRID", (4.0,))


def _flight(seed: int, onset_s: float | None, fault: str = "engine", land: bool = False) -> Flight:
    """Engine: airspeed error steps up; surface faults: roll error spread triples; ``land``:
    a commanded descent over the last 15 s (sinks at 3 m/s, altitude error flat)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 70.0, 0.1)
    x = np.full((t.size, len(CHANNELS)), np.nan)
    aspd = rng.normal(0.0, 0.3, t.size)
    roll = rng.normal(0.0, 2.0, t.size)
    vel_d = rng.normal(0.0, 0.1, t.size)
    alt_err = rng.normal(0.0, 0.2, t.size)
    if onset_s is not None and fault == "engine":
        aspd += np.where(t >= onset_s, 3.0, 0.0)
    elif onset_s is not None:
        roll *= np.where(t >= onset_s, 3.0, 1.0)
    if land:
        vel_d += np.where(t >= 55.0, 3.0, 0.0)
        aspd += np.where(t >= 55.0, 3.0, 0.0)  # looks like an engine fault, but commanded
    x[:, CH_IDX["aspd_error_m_s"]] = aspd
    x[:, CH_IDX["roll_error_deg"]] = roll
    x[:, CH_IDX["vel_d_m_s"]] = vel_d
    x[:, CH_IDX["alt_error_m"]] = alt_err
    x[::4, CH_IDX["ang_vel_x_rad_s"]] = rng.normal(0.0, 0.1, x[::4].shape[0])  # 2.5 Hz
    return synthetic_flight(seed, fault, onset_s, t, x)


def test_slope_and_commanded_climb_follow_a_ramp_and_a_descent() -> None:
    tr = FeatureTracker(warmup_s=1.0)
    for i in range(300):  # altitude error ramps at +0.5 m/s while the plane sinks at 0.5 m/s
        t = 0.05 * i
        tr.update({"alt_error_m": 0.5 * t, "vel_d_m_s": 0.5}, t)
    v = tr.values()
    assert v[FEATURE_INDEX["slope:alt_error_m"]] == pytest.approx(0.5, rel=0.05)
    assert v[FEATURE_INDEX[CLIMB_CMD]] == pytest.approx(0.0, abs=0.05)  # target held: a fault
    tr = FeatureTracker(warmup_s=1.0)
    for i in range(300):  # landing: sinks at 3 m/s with a flat error -> commanded descent
        tr.update({"alt_error_m": 0.0, "vel_d_m_s": 3.0}, 0.05 * i)
    assert tr.values()[FEATURE_INDEX[CLIMB_CMD]] == pytest.approx(-3.0, abs=0.05)


def test_the_gate_only_drains_the_cusum() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    lo = np.full(t.size, 5.0)
    gate = t >= 1.0  # S reaches 2.5 at 0.5 s, then only drains (log-odds - 0 > 0: stays)
    cr = first_crossings(t, lo, gate)
    assert cr[(0.0, 2.0)] == 0.5 and cr[(0.0, 4.0)] is None
    assert first_crossings(t, lo)[(0.0, 4.0)] == 1.0


def test_candidates_are_the_pre_registered_ones() -> None:
    assert len(candidates("phase")) == 12 and {c[0] for c in candidates("phase")} == {1}
    assert len(candidates("heads")) == 24 and candidates("heads")[12][0] == 2
    with pytest.raises(ValueError, match="round-3 family"):
        candidates("nope")


def _train() -> list[Flight]:
    return (
        [_flight(i, 40.0 + i) for i in range(8)]
        + [_flight(20 + i, 42.0 + i, "ailerons") for i in range(6)]
        + [_flight(40 + i, None, land=i % 2 == 0) for i in range(8)]
    )


@pytest.mark.usefixtures("small_grid")
@pytest.mark.parametrize("family", ["phase", "heads"])
def test_round3_families_learn_on_training_flights_and_detect_unseen_ones(family: str) -> None:
    cfg = fit_detector(_train(), seed=0, family=family)
    assert cfg.model is not None and cfg.model.feature_set == "P"
    alarm = alarm_time_s(_flight(99, 45.0), cfg)
    assert alarm is not None and 45.0 <= alarm < 50.0
    assert alarm_time_s(_flight(98, None), cfg) is None


@pytest.mark.parametrize("gate", [False, True])
def test_the_online_detector_alarms_where_the_offline_trace_says(gate: bool) -> None:
    train = _train()
    single = build_config(train, 1, "P", gate, 4.0, ((1.0, 0.5),))
    heads = build_config(train, 2, "P", gate, 4.0, ((1.0, 0.5), (2.0, 1.0)))
    assert isinstance(single.model, LogitModel) and single.model.gate is gate
    hm = heads.model
    assert isinstance(hm, HeadsModel) and hm.names == ("engine", "surface")
    for f in (_flight(97, 50.0), _flight(96, 35.0, "ailerons"), _flight(95, None, land=True)):
        tr = feature_trace(f)
        mask = gate_mask(tr.x) if gate else None
        m = single.model
        off = first_crossings(tr.t_s, m.log_odds_rows(tr.x), mask)[(m.allowance, m.threshold)]
        assert alarm_time_s(f, single) == off
        per_head = [
            first_crossings(tr.t_s, h.log_odds_rows(tr.x), mask)[(h.allowance, h.threshold)]
            for h in hm.heads
        ]
        got = [v for v in per_head if v is not None]
        assert alarm_time_s(f, heads) == (min(got) if got else None)


def test_a_heads_detection_names_its_head_and_bad_input_is_counted() -> None:
    def head(w: float) -> LogitModel:
        return LogitModel(("lvl:aspd_error_m_s",), (0.0,), (1.0,), (w,), -2.0, 0.0, 1.0)

    hm = HeadsModel((head(0.0), head(4.0)), ("engine", "surface"))
    det = OnlineDetector(DetectorConfig(channels=("aspd_error_m_s",), warmup_s=1.0, model=hm))
    assert det.feed({"aspd_error_m_s": math.nan}, 0.0) is None
    hit = None
    for i in range(1, 60):
        hit = hit or det.feed({"aspd_error_m_s": 2.0}, 0.1 * i)
    assert hit is not None and hit.fault_hint == "surface"
    assert det.stats.dropped == 1
    with pytest.raises(ValueError, match="heads model"):
        HeadsModel((), ())
