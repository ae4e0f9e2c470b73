"""Reliability of the live companion swarm on loopback: the leader killed mid-flight is
replaced and the delivery completes (with the decisions the offline simulator makes from the
failure measured in flight); a 5-second vehicle link loss mid-segment is survived; a one-pad stop
hands its pad over."""

from __future__ import annotations

import asyncio
from pathlib import Path

from companion.app.pilot import Stage
from companion.app.runtime import Companion
from companion.core.compose import Degradation, make_composer
from companion.core.energy import PAPER_PROFILE
from companion.core.sim import FailureScenario, ScenarioPredictor, run_mission
from companion.core.skyway import default_network
from tests.companion._app_harness import Harness, run_live, swarm_toml

SCENARIO_3 = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 5
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone]]
id = 2
payload_kg = 0.5
[[drone]]
id = 3
payload_kg = 0.4
"""


SCENARIO_KILL = (
    SCENARIO_3
    + """[drone.soft_failure]
at_s = 100.0
multiplier = 1.6
"""
)


async def _wait_for(cond: object, timeout_s: float) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while not cond():  # type: ignore[operator]
        if loop.time() > end:
            raise AssertionError("condition not reached in time")
        await asyncio.sleep(0.05)


async def test_leader_killed_mid_flight_is_replaced_and_delivery_completes(
    tmp_path: Path,
) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO_KILL)  # drone 3 soft-fails (1.6x) at t = 100 s
    cfg = swarm_toml(3, (0.3, 0.5, 0.4), 63, (150.0, 500.0), history_dir=tmp_path / "h",
                     predictor="model")  # fmt: skip
    events: dict[str, object] = {}

    async def during(
        h: Harness, comps: dict[int, Companion], tasks: dict[int, asyncio.Task[int]]
    ) -> None:
        leader = comps[1]
        # wait until leg 1 is being flown by everyone, then kill the leader's companion
        await _wait_for(
            lambda: all(c.core.pilot.stage is Stage.CRUISE for c in comps.values()), 40.0
        )
        assert leader.peer is not None and leader.peer.node.is_leader
        tasks[1].cancel()  # killed: its sockets go silent
        await asyncio.gather(tasks[1], return_exceptions=True)
        events["killed_at_leg"] = len(leader.core.plan.legs)
        await _wait_for(lambda: comps[2].peer is not None and comps[2].peer.node.is_leader, 10.0)
        events["new_leader"] = 2
        # a supervisor restarts it; it resumes the flight from the peers' plan
        again = h.companion(leader.cfg, 1)
        comps[1] = again
        await again.start()
        h.connect(comps)
        tasks[1] = asyncio.create_task(again.run(60.0))

    run = await run_live(tmp_path, cfg, scenario, speedup=25.0, timeout_s=60.0, during=during)
    assert events.get("new_leader") == 2, run.lines[-30:]
    assert events["killed_at_leg"] == 1
    plan = run.plan()
    assert plan["done"], run.lines[-30:]
    assert len(plan["legs"]) >= 2
    assert plan["leader"] == 2  # leg 2 and the end were decided by the replacement
    assert all(c.core.legs_done == len(plan["legs"]) for c in run.companions.values())
    assert all(code == 0 for code in run.codes.values()), run.codes
    assert any("resuming at leg" in ln or "resuming flight" in ln for ln in run.lines)
    assert all(d["hard_failure_s"] is None for d in run.truth["drones"])
    # the default predictor (model + confirmation from energy): the offline simulator fed the
    # failure as measured in flight makes the same decisions, across the change of leader
    c = run.companions[3].core.watch.confirmed
    assert c is not None and abs(c.multiplier - 1.6) < 0.05
    t0 = plan["t0_vehicle_s"]
    known = (None, None, Degradation(c.onset_vehicle_s - t0, c.multiplier))
    net = default_network()
    offline = run_mission(
        make_composer("heuristic", net, PAPER_PROFILE), net, PAPER_PROFILE, run.cfg.request,
        ScenarioPredictor(PAPER_PROFILE, FailureScenario(known, (None, None, None))), known,
    )  # fmt: skip
    live_legs = [(tuple(lg["path"]), lg["decision"], tuple(v for _, v in lg["phases"]))
                 for lg in plan["legs"]]  # fmt: skip
    off_legs = [(lg.path, lg.decision.value, tuple(p.speed_m_s for p in lg.phases))
                for lg in offline.legs]  # fmt: skip
    assert live_legs == off_legs
    assert plan["state_time_s"] == offline.delivery_s


SCENARIO_LINK = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 9
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[[drone.link_loss]]
start_s = {start}
end_s = {end}
[[drone]]
id = 2
payload_kg = 0.4
"""


async def test_signed_vehicle_link_loss_mid_segment_reconnects_and_flight_continues(
    tmp_path: Path,
) -> None:
    speedup = 5.0
    scenario = tmp_path / "scenario.toml"
    # a 5 s (wall) link loss, i.e. 25 simulated seconds, while the drones cruise
    scenario.write_text(SCENARIO_LINK.format(start=40.0, end=40.0 + 5.0 * speedup))
    # the vehicle link is MAVLink 2 signed: recovery must resume the signed stream
    key = "a1" * 32
    cfg = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                     predictor="model", sign_key=key)  # fmt: skip
    seen: dict[str, object] = {}

    async def during(
        h: Harness, comps: dict[int, Companion], tasks: dict[int, asyncio.Task[int]]
    ) -> None:
        c = comps[1]
        await _wait_for(lambda: c.core.counters.link_lost > 0, 40.0)
        seen["stage_at_loss"] = c.core.pilot.stage
        seen["alt_at_loss"] = c.core.view.rel_alt_m

    run = await run_live(tmp_path, cfg, scenario, speedup=speedup, timeout_s=60.0, during=during)
    c1 = run.companions[1]
    assert seen["stage_at_loss"] is Stage.CRUISE, run.lines[-20:]
    assert c1.link is not None and c1.link.endpoint.config.sign_key_hex == key
    st = c1.link.endpoint.stats
    assert st.frames_in > 100 and st.bad_signature == 0 and st.unsigned_rejected == 0
    lost = c1.core.counters.link_lost
    assert lost >= 1 and c1.core.counters.link_recovered == lost
    plan = run.plan()
    assert plan["done"] and c1.core.legs_done == 1
    assert all(code == 0 for code in run.codes.values()), run.codes
    # the gap is in the durable history (4-6 s of wall time, the link loss)
    from companion.store.history import FlightHistory

    with FlightHistory.open(tmp_path / "h" / "drone1.sqlite", 1) as hist:
        gaps = hist.link_gaps()
    assert any(3.0 <= g.end_s - g.start_s <= 8.0 for g in gaps), gaps
    d1 = next(d for d in run.truth["drones"] if d["sysid"] == 1)
    assert d1["hard_failure_s"] is None


async def test_one_pad_stop_charges_first_come_first_served_and_completes(
    tmp_path: Path,
) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO_3)
    # 0 -> 97 -> 122: node 97 has a single charging pad for the three drones
    cfg = swarm_toml(3, (0.3, 0.5, 0.4), 122, (300.0, 900.0), history_dir=tmp_path / "h",
                     predictor="model")  # fmt: skip
    run = await run_live(tmp_path, cfg, scenario, speedup=30.0, timeout_s=75.0)
    plan = run.plan()
    assert plan["done"], run.lines[-30:]
    assert [leg["path"][-1] for leg in plan["legs"]] == [97, 122]
    assert all(c.core.legs_done == 2 for c in run.companions.values())
    assert all(code == 0 for code in run.codes.values()), run.codes
    assert sum(c.core.pilot.hops for c in run.companions.values()) >= 2  # two pads handed over
    for d in run.truth["drones"]:
        at_97 = [e for e in d["charging"] if e["node"] == 97]
        assert any(e["event"] == "full" for e in at_97), d["charging"]
        assert d["hard_failure_s"] is None
