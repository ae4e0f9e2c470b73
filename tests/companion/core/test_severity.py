"""Severity: the paper's worked numbers and the prediction-driven DLS/SLS."""

from __future__ import annotations

import pytest

from companion.core.energy import PAPER_PROFILE
from companion.core.severity import (
    FailurePrediction,
    SeverityLevel,
    consumption_pct_per_s,
    dls,
    drone_severity,
    hard_threshold,
    severity_level,
    sls,
)
from companion.core.taxonomy import DroneFailure

# The paper's example: DEC at the failure time 20 %, at the next node 80 % (σ = 0.2).
DEC_FT, DEC_NODE = 20.0, 80.0


def aec_node_for(target_dls: float) -> float:
    return DEC_FT + (DEC_NODE - DEC_FT) / (1.0 - target_dls)


def test_paper_worked_example() -> None:
    sigma = hard_threshold(DEC_NODE)
    assert sigma == pytest.approx(0.2)
    d1 = dls(DEC_NODE, DEC_FT, aec_node_for(0.4), DEC_FT)
    d2 = dls(DEC_NODE, DEC_FT, aec_node_for(0.14), DEC_FT)
    d3 = dls(DEC_NODE, DEC_FT, aec_node_for(0.08), DEC_FT)
    assert (d1, d2, d3) == pytest.approx((0.4, 0.14, 0.08))
    assert d1 > sigma  # D1 fails hard
    assert d2 < sigma and d3 < sigma  # D2, D3 soft
    assert d2 > d3  # D2 more severe than D3


def test_dls_is_zero_without_extra_consumption() -> None:
    assert dls(80.0, 20.0, 80.0, 20.0) == 0.0


def test_levels_by_thirds() -> None:
    assert severity_level(0.1) is SeverityLevel.LOW
    assert severity_level(0.34) is SeverityLevel.MID
    assert severity_level(0.9) is SeverityLevel.HIGH


def test_drone_severity_from_prediction() -> None:
    p = PAPER_PROFILE
    v = p.base_speed_m_s
    seg = 3000.0
    t_node = seg / v
    none = drone_severity(1, p, 0.5, v, seg, 100.0, None)
    assert none.failure is DroneFailure.NONE and none.dls == 0.0
    later = drone_severity(1, p, 0.5, v, seg, 100.0, FailurePrediction(t_node + 1.0, 60.0))
    assert later.failure is DroneFailure.NONE
    # uptime long enough -> mild; short -> severe, and a drone that cannot reach fails hard
    mild = drone_severity(2, p, 0.5, v, seg, 100.0, FailurePrediction(t_node / 3, 3000.0))
    severe = drone_severity(3, p, 0.5, v, seg, 100.0, FailurePrediction(t_node / 3, 60.0))
    assert 0.0 < mild.dls < severe.dls
    assert mild.failure is DroneFailure.SOFT
    assert severe.failure is DroneFailure.HARD
    rate = consumption_pct_per_s(p, v, 0.5)
    assert severe.multiplier == pytest.approx((100.0 - rate * t_node / 3) / 60.0 / rate)


def test_sls_mean_over_failing() -> None:
    p = PAPER_PROFILE
    v = p.base_speed_m_s
    a = drone_severity(1, p, 0.5, v, 3000.0, 100.0, FailurePrediction(10.0, 900.0))
    b = drone_severity(2, p, 0.5, v, 3000.0, 100.0, FailurePrediction(10.0, 400.0))
    c = drone_severity(3, p, 0.5, v, 3000.0, 100.0, None)
    assert sls([a, b, c]) == pytest.approx((a.dls + b.dls) / 2)
    assert sls([c]) == 0.0


def test_prediction_validation() -> None:
    with pytest.raises(ValueError):
        FailurePrediction(-1.0, 10.0)
    with pytest.raises(ValueError):
        FailurePrediction(1.0, 0.0)
