"""Round 4's ``wide`` family (feature set Y = P + yaw-error level/RMS/z) on tiny synthetic
flights: the yaw features are read, chosen when only the yaw error tells, online == offline."""

from __future__ import annotations

import numpy as np
import pytest

from companion.detect.core import OnlineDetector
from companion.detect.features import FEATURE_INDEX, FEATURE_SETS, FeatureTracker
from companion.detect.logit import LogitModel
from companion.detect.offline import alarm_time_s, fit_detector
from companion.detect.phase import build_config, candidates
from companion.detect.supervised import feature_trace, first_crossings
from companion.features.samples import CH_IDX, CHANNELS, Sample
from companion.features.vectors import Flight
from tests.companion.detect.synthetic import synthetic_flight


def _flight(seed: int, onset_s: float | None) -> Flight:
    """A rudder fault: the yaw error's level steps by 15 deg at the onset; nothing else moves."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 70.0, 0.1)
    x = np.full((t.size, len(CHANNELS)), np.nan)
    yaw = rng.normal(0.0, 3.0, t.size)
    if onset_s is not None:
        yaw += np.where(t >= onset_s, 15.0, 0.0)
    x[:, CH_IDX["yaw_error_deg"]] = yaw
    x[:, CH_IDX["aspd_error_m_s"]] = rng.normal(0.0, 0.3, t.size)
    x[:, CH_IDX["roll_error_deg"]] = rng.normal(0.0, 2.0, t.size)
    return synthetic_flight(seed, "rudder", onset_s, t, x)


def _train() -> list[Flight]:
    return [_flight(i, 40.0 + i) for i in range(8)] + [_flight(40 + i, None) for i in range(6)]


def test_wide_candidates_add_feature_set_y_after_the_round3_ones() -> None:
    c = candidates("wide")
    assert c[:12] == candidates("phase") and {x[1] for x in c[12:]} == {"Y"}
    assert set(FEATURE_SETS["Y"]) - set(FEATURE_SETS["P"]) == {
        "lvl:yaw_error_deg",
        "rms:yaw_error_deg",
        "z:yaw_error_deg",
    }


def test_the_tracker_reads_the_yaw_error() -> None:
    tr = FeatureTracker(warmup_s=1.0)
    for i in range(100):
        tr.update({"yaw_error_deg": 10.0}, 0.05 * i)
    assert tr.values()[FEATURE_INDEX["lvl:yaw_error_deg"]] == pytest.approx(10.0)
    assert tr.values()[FEATURE_INDEX["rms:yaw_error_deg"]] == pytest.approx(10.0)


def test_wide_family_chooses_y_when_only_the_yaw_error_tells(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr("companion.detect.phase.SETS", ("P",))
    monkeypatch.setattr("companion.detect.phase.W_GRID", (4.0,))
    cfg = fit_detector(_train(), seed=0, family="wide")
    assert cfg.model is not None and cfg.model.feature_set == "Y"
    assert "yaw_error_deg" in cfg.channels
    alarm = alarm_time_s(_flight(99, 45.0), cfg)
    assert alarm is not None and 45.0 <= alarm < 50.0
    assert alarm_time_s(_flight(98, None), cfg) is None


def test_online_wide_detector_alarms_where_the_offline_trace_says() -> None:
    cfg = build_config(_train(), 1, "Y", False, 4.0, ((1.0, 0.5),))
    m = cfg.model
    assert isinstance(m, LogitModel) and m.feature_set == "Y"
    offs = []
    for f in (_flight(97, 50.0), _flight(96, None)):
        tr = feature_trace(f)
        off = first_crossings(tr.t_s, m.log_odds_rows(tr.x))[(m.allowance, m.threshold)]
        offs.append(off)
        assert alarm_time_s(f, cfg) == off
        det = OnlineDetector(cfg)  # live: one Sample per message, as MessageSampler gives
        assert f.samples is not None
        live = None
        for s in f.samples.samples():
            hit = det.feed(Sample(s.t_s, s.values, "NAV_CONTROLLER_OUTPUT"), s.t_s)
            live = live if live is not None else hit
        assert (live.t_s if live is not None else None) == off
    assert offs[0] is not None and 50.0 <= offs[0] < 55.0 and offs[1] is None
