"""``[swarm] risk_q``: the leader plans on a pessimistic quantile of the shipped intervals, and
the offline simulator with the same wrapper takes the same decisions."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from companion.app.core import CompanionCore
from companion.app.learning import LatestPrediction, forecast_latest, uptime_full_s
from companion.app.mission import MissionLeader, ReplayPredictor
from companion.app.protocol import Status
from companion.config import ConfigError, loads_config
from companion.core.compose import Composer, Degradation, Leg, MissionState, make_composer
from companion.core.compose.risk import RiskComposer, with_risk
from companion.core.energy import PAPER_PROFILE
from companion.core.forecast import FailureForecast
from companion.core.model import DeliveryWindow, Request
from companion.core.sim import run_mission
from companion.core.skyway import default_network
from companion.predict.intervals import load_intervals
from tests.companion._app_harness import swarm_toml

NET = default_network()
REQ = Request(1, 0, 63, (0.3, 0.5, 0.4), DeliveryWindow(200.0, 400.0))


def _toml(tmp_path: Path, extra: str = "") -> str:
    text = swarm_toml(2, (0.5, 0.5), 3, (0.0, 2000.0), predictor="model", history_dir=tmp_path)
    return text.replace("[swarm]\n", f"[swarm]\n{extra}\n", 1)


def test_risk_q_defaults_off_and_is_validated_with_one_line(tmp_path: Path) -> None:
    assert loads_config(_toml(tmp_path), "s.toml").risk_q is None
    assert loads_config(_toml(tmp_path, 'risk_q = "off"'), "s.toml").risk_q is None
    assert loads_config(_toml(tmp_path, "risk_q = 0.1"), "s.toml").risk_q == 0.1
    for bad in ("0", "1", "1.5", "-0.1", '"low"', "true", "nan"):
        with pytest.raises(ConfigError, match=r"swarm\.risk_q") as exc:
            loads_config(_toml(tmp_path, f"risk_q = {bad}"), "s.toml")
        assert str(exc.value).startswith("s.toml: swarm.risk_q: must be") and "\n" not in str(
            exc.value
        )
    with pytest.raises(ConfigError, match=r"swarm\.intervals: .*cannot read"):
        loads_config(_toml(tmp_path, 'risk_q = 0.2\nintervals = "nope.json"'), "s.toml", tmp_path)


def test_the_leader_plans_through_a_risk_composer_around_the_shipped_intervals(
    tmp_path: Path,
) -> None:
    off = CompanionCore(loads_config(_toml(tmp_path), base_dir=tmp_path), 1, say=lambda s: None)
    assert off.mission.planner is off.composer  # today's behaviour: point forecasts
    lines: list[str] = []
    cfg = loads_config(_toml(tmp_path, "risk_q = 0.2"), base_dir=tmp_path)
    core = CompanionCore(cfg, 1, say=lines.append)
    planner = core.mission.planner
    assert isinstance(planner, RiskComposer) and planner.q == 0.2
    assert planner.inner is core.composer
    shipped = load_intervals()
    assert planner.spread.ttf_quantile_s(120.0, 0.2) == shipped.ttf_quantile_s(120.0, 0.2)
    assert any("0.2-quantile" in line for line in lines)
    core.mission.composer = make_composer("greedy", core.net, core.profile)  # envelope rebuild
    rebuilt = core.mission.planner
    assert isinstance(rebuilt, RiskComposer) and rebuilt.inner is core.mission.composer
    assert core.report()["risk_q"] == 0.2


class _Recording:
    """A composer that records the forecasts it is called with."""

    def __init__(self, inner: Composer) -> None:
        self.inner = inner
        self.name = inner.name
        self.seen: list[tuple[FailureForecast | None, ...]] = []

    def next_leg(self, state: MissionState, predictions: Sequence[FailureForecast | None]) -> Leg:
        self.seen.append(tuple(predictions))
        return self.inner.next_leg(state, predictions)


@pytest.mark.parametrize("q", [0.1, 0.5])
def test_live_leader_and_offline_sim_take_the_same_decisions_for_the_same_risk_q(
    q: float,
) -> None:
    spread = load_intervals()
    rec = _Recording(make_composer("heuristic", NET, PAPER_PROFILE))
    leader = MissionLeader(
        NET, PAPER_PROFILE, rec, REQ, (1, 2, 3), horizon_s=400.0, risk_q=q, spread=spread
    )
    t0 = 10.0
    up = uptime_full_s(PAPER_PROFILE, REQ.packages_kg[1], 1.6)
    f2 = forecast_latest(LatestPrediction(120.0, up, 5.0), 2, t0 - 5.0, PAPER_PROFILE, 0.5)
    assert f2 is not None
    statuses = {2: Status(2, 0, "landed", 100.0, True, t0, None, f2)}
    plan = leader.next_plan(leader.initial_plan(1), 1, statuses, t0)
    # the plan records the point forecast; the composer saw the q-quantile of it
    point = plan.legs[0].forecasts[1]
    assert point is not None and point[0] == 120.0 and point[1] == pytest.approx(1.6)
    seen = rec.seen[0][1]
    assert seen is not None and seen.ttf_s == pytest.approx(spread.ttf_quantile_s(120.0, q))
    assert seen.multiplier == pytest.approx(spread.multiplier_quantile(f2.multiplier, q))
    st2 = Status(2, 1, "landed", 40.0, True, 200.0, (t0 + 90.0, 1.6))  # confirmed in flight
    for _ in range(12):
        if plan.done:
            break
        plan = leader.next_plan(plan, 1, {2: st2}, t0 + 600.0)
    assert plan.done
    recorded = [list(leg.forecasts) for leg in plan.legs]
    true = (None, Degradation(90.0, 1.6), None)
    offline_composer = with_risk(make_composer("heuristic", NET, PAPER_PROFILE), q, spread)
    off = run_mission(offline_composer, NET, PAPER_PROFILE, REQ, ReplayPredictor(recorded), true)
    assert [(leg.path, leg.decision.value, leg.phases) for leg in off.legs] == [
        (lp.path, lp.decision, lp.speed_phases) for lp in plan.legs
    ]
    assert off.delivery_s == pytest.approx(plan.state_time_s)
