"""Planning against a pessimistic quantile: RiskComposer and the calibrated failure draws."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pytest

from companion.core.compose import HeuristicComposer, OptimalComposer, with_risk
from companion.core.compose.base import Leg, MissionState
from companion.core.compose.risk import RiskComposer, pessimistic_forecast, validate_risk_q
from companion.core.energy import PAPER_PROFILE as P
from companion.core.forecast import FailureForecast
from companion.core.sim import (
    FailureModel,
    ScenarioPredictor,
    draw_calibrated_scenario,
    run_mission,
)
from tests.companion.core.compose.nets import line_network, request


class Uniform:
    """Truth uniform within ±``half_s`` of the predicted TTF; uptime ×/÷ e^0.2 (log-uniform)."""

    def __init__(self, half_s: float = 60.0) -> None:
        self.half_s = half_s

    def ttf_quantile_s(self, ttf_s: float, q: float) -> float:
        return max(0.0, ttf_s + self.half_s * (2.0 * q - 1.0))

    def multiplier_quantile(self, multiplier: float, q: float) -> float:
        return max(1.0, multiplier * math.exp(-0.2 * (2.0 * q - 1.0)))


class Recorder:
    """A composer stand-in that records the forecasts it is given."""

    name = "recorder"

    def __init__(self, inner: HeuristicComposer) -> None:
        self.inner = inner
        self.seen: list[tuple[FailureForecast | None, ...]] = []

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        self.seen.append(tuple(predictions))
        return self.inner.next_leg(state, predictions)


def test_low_q_plans_for_an_earlier_and_worse_failure() -> None:
    f = FailureForecast(2, 300.0, 1.4, 10.0)
    lo = pessimistic_forecast(f, 0.1, Uniform())
    mid = pessimistic_forecast(f, 0.5, Uniform())
    assert lo.ttf_s == pytest.approx(252.0) and lo.multiplier > 1.4
    assert mid.ttf_s == pytest.approx(300.0) and mid.multiplier == pytest.approx(1.4)
    assert lo.drone_id == 2 and lo.made_at_vehicle_s == 10.0
    # a failure in progress is observed, not predicted: unchanged
    now = FailureForecast(2, 0.0, 1.4, 10.0)
    assert pessimistic_forecast(now, 0.1, Uniform()) is now


@pytest.mark.parametrize("q", [0.0, 1.0, -0.1, 1.5, float("nan"), float("inf")])
def test_risk_level_must_be_strictly_between_0_and_1(q: float) -> None:
    with pytest.raises(ValueError, match="strictly between 0 and 1"):
        validate_risk_q(q)


def test_wrapper_hands_the_quantile_to_the_inner_composer_and_keeps_its_name() -> None:
    net = line_network()
    rec = Recorder(HeuristicComposer(net, P))
    comp = RiskComposer(rec, 0.2, Uniform())
    assert comp.name == "recorder"
    state = MissionState.start(request(0, 3))
    comp.next_leg(state, (FailureForecast(1, 200.0, 1.5, 0.0), None))
    seen = rec.seen[-1]
    assert seen[1] is None and seen[0] is not None and seen[0].ttf_s == pytest.approx(164.0)
    assert with_risk(rec, None, None) is rec
    with pytest.raises(ValueError, match="spread"):
        with_risk(rec, 0.1, None)


def test_pessimistic_plan_is_never_later_to_react() -> None:
    """With a failure predicted late in the flight, the 10 % plan slows down no later."""
    net = line_network((3000.0, 3000.0))
    req = request(0, 2, packages=(1.5, 0.5))
    state = MissionState.start(req)
    pred = (FailureForecast(1, 150.0, 1.9, 0.0), None)
    point = HeuristicComposer(net, P).next_leg(state, pred)
    risky = RiskComposer(HeuristicComposer(net, P), 0.1, Uniform(120.0)).next_leg(state, pred)
    assert risky.expected_battery_pct[0] <= point.expected_battery_pct[0] + 1e-9


def test_calibrated_draws_match_the_quantile_the_composer_plans_on() -> None:
    model = FailureModel(failure_prob=1.0, two_failures_prob=0.0, miss_prob=0.0)
    spread = Uniform()
    below = {0.1: 0, 0.3: 0}
    n = 0
    for rid in range(400):
        req = request(0, 3, packages=(0.5,), rid=rid)
        scen = draw_calibrated_scenario(model, req, 1200.0, 7, spread)
        again = draw_calibrated_scenario(model, req, 1200.0, 7, spread)
        assert scen == again  # seeded per request
        t, p = scen.true[0], scen.predicted[0]
        assert t is not None and p is not None
        if p.onset_s < 60.0:
            continue  # clipped at 0: the quantile is not symmetric there
        n += 1
        for q in below:
            below[q] += t.onset_s <= spread.ttf_quantile_s(p.onset_s, q)
    for q, k in below.items():
        assert abs(k / n - q) < 0.06, (q, k / n)


def test_risk_composer_flies_a_mission_like_any_composer() -> None:
    net = line_network()
    req = request(0, 3, packages=(0.5, 1.0))
    model = FailureModel(failure_prob=1.0)
    scen = draw_calibrated_scenario(model, req, 600.0, 3, Uniform())
    for comp in (HeuristicComposer(net, P), OptimalComposer(net, P)):
        res = run_mission(
            RiskComposer(comp, 0.1, Uniform()), net, P, req, ScenarioPredictor(P, scen), scen.true
        )
        assert res.approach == comp.name and res.outcome in (
            "on_time",
            "early",
            "late",
            "non_simultaneous",
            "hard_failure",
        )
