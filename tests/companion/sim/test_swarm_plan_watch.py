"""Issue 17 item 3 in the in-memory swarm: a vehicle slower than planned is noticed in flight,
the leader re-plans the rest of the delivery with the speed it flies, later legs hold."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import loads_config
from companion.mavlink.names import Event
from companion.sim.swarm import InMemorySwarm
from sitl_mock.dynamics import PointMass
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml

SCENARIO_2 = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 7
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone]]
id = 2
payload_kg = 0.4
"""

CAP_M_S = 20.0
"""Drone 2's vehicle accepts any commanded speed and flies at most this (as the issue's
ArduCopter SITL: DO_CHANGE_SPEED 29.2 accepted, 15 m/s flown at WPNAV_SPEED)."""


def _cap(pm: PointMass, cap_m_s: float, monkeypatch: pytest.MonkeyPatch) -> None:
    orig = pm.set_speed

    def capped(speed_m_s: float, airspeed: bool = False) -> None:
        orig(min(speed_m_s, cap_m_s), airspeed)

    monkeypatch.setattr(pm, "set_speed", capped)


@pytest.fixture(scope="module")
def slow(tmp_path_factory: pytest.TempPathFactory) -> InMemorySwarm:
    tmp = tmp_path_factory.mktemp("slow")
    sc = tmp / "scenario.toml"
    sc.write_text(SCENARIO_2)
    toml = swarm_toml(2, (0.3, 0.4), 85, (300.0, 2000.0), history_dir=tmp / "h",
                      cruise_alt_m=30.0, scenario=sc)  # fmt: skip
    sw = InMemorySwarm(loads_config(toml, "t.toml", tmp), load_scenario(sc), speedup=25.0)
    with pytest.MonkeyPatch.context() as mp:
        _cap(sw.vehicles[2].pm, CAP_M_S, mp)
        sw.run(4000.0)
    sw.close()
    return sw


def test_the_slow_vehicle_is_noticed_once_with_the_speed_it_flies(slow: InMemorySwarm) -> None:
    rep = slow.core(2).report()["plan_watch"]
    kinds = [(e["leg_index"], e["kind"]) for e in rep["events"]]
    assert kinds == [(0, "speed")], rep
    ev = rep["events"][0]
    assert ev["commanded_m_s"] > 25.0  # planned at the paper's speeds
    assert abs(ev["flown_m_s"] - CAP_M_S) < 0.5
    assert abs(rep["flown_m_s"] - CAP_M_S) < 0.5
    lines = [x for x in slow.lines if "plan not held" in x]
    assert len(lines) == 1 and "drone 2: plan not held on leg 1 (speed): commanded" in lines[0]
    assert slow.core(1).report()["plan_watch"]["events"] == []  # the other drone held it
    legs = slow.core(2).report()["legs"]
    assert legs[0]["plan_not_held"][0]["kind"] == "speed"


def test_the_leader_replans_the_rest_with_the_speed_flown(slow: InMemorySwarm) -> None:
    plan = slow.core(1).plan
    assert plan.done, slow.lines[-10:]
    assert len(plan.legs) >= 2
    assert max(v for _, v in plan.legs[0].phases) > 25.0
    flown = slow.core(2).plan_hold.flown_m_s
    assert flown is not None
    for leg in plan.legs[1:]:  # planned within the speed flown
        assert all(v <= flown + 1e-6 for _, v in leg.phases), leg
    assert any("drone 2 flies at most" in x and "(leader)" in x for x in slow.lines)
    assert slow.core(1).mission.speed_cap_m_s == flown
    assert slow.core(1).report()["plan_watch"]["speed_cap_m_s"] == flown


def test_the_ground_station_gets_the_plan_not_held_event(tmp_path: Path) -> None:
    from companion.app.core import CompanionCore
    from companion.app.plan_watch import PlanNotHeld
    from companion.mavlink.dialect import decode_frame
    from groundlink.tlog import StreamParser

    toml = swarm_toml(2, (0.3, 0.4), 85, (300.0, 2000.0), history_dir=tmp_path,
                      predictor="model")  # fmt: skip
    c = CompanionCore(loads_config(toml), 2, say=lambda s: None)
    c.gcs_enabled = True
    c._plan_not_held(PlanNotHeld(0, 50.0, "speed", 29.2, 15.0, 200.0, 380.0, 3.0))
    msgs = [decode_frame(f.raw) for f in StreamParser().feed(b"".join(c.gcs_out), 0)]
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    events = [m.value for m in msgs if m.get_type() == "NAMED_VALUE_INT"]
    assert texts == ["D2 plan not held: 15.0/29.2m/s"] and events == [Event.PLAN_NOT_HELD]
    assert Event(24).label == "plan not held"
