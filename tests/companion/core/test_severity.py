"""Severity: the paper's worked numbers and the forecast-driven DLS/SLS."""

from __future__ import annotations

import pytest

from companion.core.energy import PAPER_PROFILE
from companion.core.severity import (
    SeverityLevel,
    consumption_pct_per_s,
    dls,
    drone_severity,
    hard_threshold,
    implied_multiplier,
    severity_level,
    sls,
    uptime_after_onset_s,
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


def _k(p: object, uptime_s: float, ft_s: float) -> float:
    """The multiplier of a drone that flies ``uptime_s`` after a failure ``ft_s`` in (paper)."""
    rate = consumption_pct_per_s(PAPER_PROFILE, PAPER_PROFILE.base_speed_m_s, 0.5)
    return implied_multiplier(100.0 - rate * ft_s, uptime_s, rate)


def test_drone_severity_from_forecast() -> None:
    p = PAPER_PROFILE
    v = p.base_speed_m_s
    seg = 3000.0
    t_node = seg / v
    none = drone_severity(1, p, 0.5, v, seg, 100.0, None, 1.0)
    assert none.failure is DroneFailure.NONE and none.dls == 0.0
    later = drone_severity(1, p, 0.5, v, seg, 100.0, t_node + 1.0, 3.0)
    assert later.failure is DroneFailure.NONE
    # uptime long enough -> mild; short -> severe, and a drone that cannot reach fails hard
    ft = t_node / 3
    mild = drone_severity(2, p, 0.5, v, seg, 100.0, ft, _k(p, 3000.0, ft))
    severe = drone_severity(3, p, 0.5, v, seg, 100.0, ft, _k(p, 60.0, ft))
    assert 0.0 < mild.dls < severe.dls
    assert mild.failure is DroneFailure.SOFT
    assert severe.failure is DroneFailure.HARD
    rate = consumption_pct_per_s(p, v, 0.5)
    assert severe.multiplier == pytest.approx((100.0 - rate * t_node / 3) / 60.0 / rate)
    # a failure in progress begins at the segment start
    now = drone_severity(4, p, 0.5, v, seg, 100.0, -5.0, 2.0)
    assert now.failure_after_s == 0.0 and now.multiplier == 2.0


def test_uptime_after_onset_inverts_the_paper_convention() -> None:
    p = PAPER_PROFILE
    rate = consumption_pct_per_s(p, p.base_speed_m_s, 0.5)
    up = uptime_after_onset_s(p, 0.5, 90.0, 30.0, 2.0)
    assert up == pytest.approx((90.0 - rate * 30.0) / (2.0 * rate))
    assert implied_multiplier(90.0 - rate * 30.0, up, rate) == pytest.approx(2.0)
    # an onset beyond the current charge: the drone will have recharged by then
    assert uptime_after_onset_s(p, 0.5, 10.0, 1e5, 2.0) == pytest.approx(100.0 / (2.0 * rate))


def test_sls_mean_over_failing() -> None:
    p = PAPER_PROFILE
    v = p.base_speed_m_s
    a = drone_severity(1, p, 0.5, v, 3000.0, 100.0, 10.0, _k(p, 900.0, 10.0))
    b = drone_severity(2, p, 0.5, v, 3000.0, 100.0, 10.0, _k(p, 400.0, 10.0))
    c = drone_severity(3, p, 0.5, v, 3000.0, 100.0, None, 1.0)
    assert sls([a, b, c]) == pytest.approx((a.dls + b.dls) / 2)
    assert sls([c]) == 0.0
