"""The one failure forecast: its fields' ranges, aging and horizon gating."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.forecast import FailureForecast


def test_fields_are_checked() -> None:
    for ttf, k, at in ((-1.0, 1.5, 0.0), (math.nan, 1.5, 0.0), (math.inf, 1.5, 0.0),
                       (1.0, 0.9, 0.0), (1.0, math.nan, 0.0), (1.0, 1.5, math.nan)):  # fmt: skip
        with pytest.raises(ValueError):
            FailureForecast(1, ttf, k, at)
    FailureForecast(1, 0.0, 1.0, -5.0)  # failing now, no extra consumption: valid


def test_aging_counts_down_to_zero_and_keeps_the_onset() -> None:
    f = FailureForecast(2, 100.0, 1.4, 50.0)
    a = f.aged(80.0)
    assert (a.ttf_s, a.made_at_vehicle_s, a.multiplier, a.drone_id) == (70.0, 80.0, 1.4, 2)
    assert a.onset_vehicle_s == f.onset_vehicle_s
    assert f.aged(500.0).ttf_s == 0.0  # in progress
    assert f.aged(10.0) is f  # never made younger


def test_gate_looks_at_the_forecast_as_made() -> None:
    f = FailureForecast(2, 400.0, 1.4, 0.0)
    assert f.gated(300.0) is None  # beyond the horizon when made: "no failure predicted" ...
    assert f.aged(200.0).gated(300.0) is not None  # ... so gate first, then age
    assert f.gated(400.0) is f
    assert f.gated(0.0) is None  # horizon 0: nothing acted upon


@given(
    ttf=st.floats(0.0, 1e6),
    at=st.floats(-1e6, 1e6),
    dt1=st.floats(0.0, 1e4),
    dt2=st.floats(0.0, 1e4),
)
def test_aging_twice_is_aging_once(ttf: float, at: float, dt1: float, dt2: float) -> None:
    f = FailureForecast(1, ttf, 1.2, at)
    once = f.aged(at + dt1 + dt2)
    twice = f.aged(at + dt1).aged(at + dt1 + dt2)
    assert twice.ttf_s == pytest.approx(once.ttf_s, abs=1e-6)
    assert twice.made_at_vehicle_s == once.made_at_vehicle_s
