"""Round 5's novelty count: live == offline, settings checked, chosen on training flights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.detect.core import OnlineDetector
from companion.detect.features import FEATURE_SETS
from companion.detect.novelty import RangeModel, RangeScorer, first_alarms, range_counts
from companion.detect.offline import alarm_time_s, fit_detector
from companion.detect.range_fit import K_GRID, build_range_config, flight_alarms, grid
from companion.features.vectors import Flight
from tests.companion.detect.test_phase import _flight


@pytest.fixture(scope="module")
def flights() -> list[Flight]:
    out = [_flight(i, 50.0 + i) for i in range(4)]
    out += [_flight(10 + i, 55.0, "rudder") for i in range(2)]
    return out + [_flight(20 + i, None) for i in range(2)] + [_flight(30, None, land=True)]


@pytest.mark.parametrize(
    "cand",
    [("C", 0.0, 2.0, 0.0), ("P", 0.1, 5.0, 0.5), ("Y", 0.25, 2.0, 1.0)],
)
@pytest.mark.parametrize("k", [1, 3, 8])
def test_the_live_detector_alarms_when_the_offline_arithmetic_says(
    flights: list[Flight], cand: tuple[str, float, float, float], k: int
) -> None:
    cfg = build_range_config(*cand, k)
    for f in flights:
        assert alarm_time_s(f, cfg) == flight_alarms(f)[cand][k], f.name


def test_an_engine_step_is_caught_after_its_onset(flights: list[Flight]) -> None:
    cfg = build_range_config("C", 0.0, 2.0, 0.0, 5)
    t = alarm_time_s(flights[0], cfg)
    assert t is not None and 50.0 <= t < 53.0


def test_the_detection_names_the_channels_out_of_range(flights: list[Flight]) -> None:
    from companion.detect.offline import _rows, flight_series

    cfg = build_range_config("C", 0.0, 2.0, 0.0, 5)
    det = OnlineDetector(cfg)
    got = None
    for t, values in _rows(flight_series(flights[0]), cfg.channels):
        got = got or det.feed(values, t)
    assert got is not None and "aspd_error_m_s" in got.channels and got.fault_hint == ""
    assert got.score >= 5


def test_no_alarm_before_the_range_has_spanned() -> None:
    m = RangeModel(("lvl:aspd_error_m_s",), lag_s=1.0, k=1, span_s=5.0)
    sc = RangeScorer(m, warmup_s=0.0, rls_tau_s=20.0)
    for i in range(40):  # a ramp: every row is a new maximum
        sc.step({"aspd_error_m_s": float(i)}, 0.1 * i)
    assert sc.s == 1.0 and not sc.fired()
    for i in range(40, 70):
        sc.step({"aspd_error_m_s": float(i)}, 0.1 * i)
    assert sc.fired() and sc.top_channels() == ("aspd_error_m_s",)


def test_counts_ignore_missing_values_and_a_hold_needs_every_row() -> None:
    t = np.arange(5.0)
    x = np.array([[np.nan, 0.0], [np.nan, 1.0], [5.0, 2.0], [6.0, 3.0], [np.nan, 4.0]])
    assert range_counts(t, x, margin=0.0, lag_s=1.0).tolist() == [0, 1, 1, 2, 1]
    assert range_counts(t, x, margin=1.0, lag_s=1.0).tolist() == [0, 1, 0, 1, 0]
    got = first_alarms(t, np.array([0, 2, 1, 2, 2]), hold_s=1.0, ks=(1, 2), t_min_s=0.0)
    assert got == {1: 2.0, 2: 4.0}
    assert first_alarms(t[:0], t[:0], hold_s=0.0, ks=(1,), t_min_s=0.0) == {1: None}


@pytest.mark.parametrize(
    "kw",
    [
        {"features": ()},
        {"features": ("nope",)},
        {"lag_s": 0.0},
        {"margin": -1.0},
        {"hold_s": math.nan},
        {"k": 0},
        {"k": 2.5},
    ],
)
def test_bad_settings_are_refused(kw: dict[str, object]) -> None:
    args: dict[str, object] = {"features": FEATURE_SETS["C"], **kw}
    with pytest.raises(ValueError, match="range model"):
        RangeModel(**args)  # type: ignore[arg-type]


def test_bad_samples_are_dropped_and_counted(flights: list[Flight]) -> None:
    det = OnlineDetector(build_range_config("C", 0.0, 2.0, 0.0, 1))
    assert det.feed({"aspd_error_m_s": math.nan}, 0.0) is None
    assert det.feed({"aspd_error_m_s": 1.0}, math.inf) is None
    assert det.stats.dropped == 2


def test_settings_are_chosen_on_the_flights_given_and_round_trip_as_json(
    flights: list[Flight],
) -> None:
    import json

    from tools.experiments.detection import _cfg_dict, _cfg_from_dict

    assert len(grid()) * len(K_GRID) == 810
    cfg = fit_detector(flights, seed=0, family="range")
    assert isinstance(cfg.model, RangeModel)
    d = _cfg_dict(cfg)
    json.dumps(d, allow_nan=False)
    assert _cfg_from_dict(d) == cfg
    for f in flights:  # a precise choice exists here: no false alarm on the flights given
        t = alarm_time_s(f, cfg)
        assert t is None or (f.onset_s is not None and t >= f.onset_s)
    assert any(alarm_time_s(f, cfg) is not None for f in flights)
