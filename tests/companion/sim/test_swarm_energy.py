"""The companion learns its vehicle's power curve from the battery, in memory (mock vehicles)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.app.energy_learning import META_PREFIX
from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from companion.store.history import FlightHistory
from sitl_mock.scenario import load_scenario
from tests.companion._app_harness import swarm_toml

SCENARIO = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 4
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
power_scale = {scale}
"""


def fly_once(tmp_path: Path, scale: float, request_id: int) -> InMemorySwarm:
    """Drone 1 flies node 0 -> 2 on a mock drawing ``scale`` x the model; same history each time."""
    text = swarm_toml(
        1, (0.3,), 2, (0.0, 900.0), history_dir=tmp_path / "h", predictor="model", cruise_alt_m=30.0
    )
    text = text.replace("[request]\n", f"[request]\nid = {request_id}\n")
    sc = tmp_path / f"scenario{request_id}.toml"
    sc.write_text(SCENARIO.format(scale=scale))
    cfg = loads_config(text, "test.toml", tmp_path)
    sw = InMemorySwarm(cfg, load_scenario(sc), speedup=10.0)
    sw.run(1500.0, stop=lambda s: s.core(1).finished(s.mono_s))
    sw.close()
    assert sw.core(1).plan.done, sw.lines[-20:]
    return sw


def used_pct(sw: InMemorySwarm) -> tuple[float, float]:
    """(planned when composed, flown) battery used on the leg, in %."""
    core = sw.core(1)
    planned = 100.0 - core.prediction_log[0]["expected_battery_pct"][0]
    flown = 100.0 - float(core.leg_times[0]["battery_pct"])
    return planned, flown


def test_on_the_mock_the_factor_is_one_and_the_plan_unchanged(tmp_path: Path) -> None:
    sw = fly_once(tmp_path, 1.0, 1)
    core = sw.core(1)
    fit = core.energy_fit
    assert fit.known and fit.hover_scale == pytest.approx(1.0, abs=0.03)
    assert core.planned_fit is not None and not core.planned_fit.known  # not worth correcting
    planned, flown = used_pct(sw)
    assert planned == pytest.approx(flown, abs=2.0)
    assert core.statuses[1].energy_fit is None  # no earlier flight: nothing to plan with yet
    assert core.report()["energy_fit"]["model"] == "scale"  # this flight's, reported


def test_a_frugal_airframe_is_learned_and_the_next_flight_plans_with_it(tmp_path: Path) -> None:
    first = fly_once(tmp_path, 0.6, 1)  # like ArduCopter SITL: less than the model says
    p1, f1 = used_pct(first)
    assert f1 == pytest.approx(0.6 * p1, rel=0.08)  # planned with the model: far off
    assert first.core(1).energy_fit.hover_scale == pytest.approx(0.6, rel=0.04)
    second = fly_once(tmp_path, 0.6, 2)  # a new flight, the same history: restored from it
    core = second.core(1)
    assert any("energy model from earlier flights" in ln for ln in second.lines)
    assert core.planned_fit is not None and core.planned_fit.known
    p2, f2 = used_pct(second)
    assert p2 == pytest.approx(f2, rel=0.05)  # planned within 5 % of flown
    assert core.energy_fit.intervals > first.core(1).energy_fit.intervals  # both flights


def test_a_hungrier_airframe_first_looks_failing_then_is_learned(tmp_path: Path) -> None:
    first = fly_once(tmp_path, 1.6, 1)
    c1 = first.core(1)
    assert c1.watch.confirmed is not None  # no earlier flight: 1.6 x the model is a failure
    assert any("energy learning stopped" in ln for ln in first.lines)
    assert c1.energy_fit.known  # what was learned before its onset is kept
    second = fly_once(tmp_path, 1.6, 2)
    c2 = second.core(1)
    assert c2.watch.confirmed is None  # the watch expects this airframe's draw now
    assert c2.planned_fit is not None and c2.planned_fit.hover_scale > 1.3
    p2, f2 = used_pct(second)
    assert p2 == pytest.approx(f2, rel=0.1)


def test_a_malformed_stored_fit_is_dropped_with_a_line(tmp_path: Path) -> None:
    hdir = tmp_path / "h"
    hdir.mkdir()
    with FlightHistory.open(hdir / "drone1.sqlite", 1, swarm_id=99) as h:
        h.begin_flight("old-1", 1.7e9)
        h.set_meta(META_PREFIX + "old-1", "{not json")
        h.end_flight(1.7e9 + 10)
        h.begin_flight("old-2", 1.7e9 + 20)
        h.set_meta(META_PREFIX + "old-2", json.dumps({"n": -3}))
        h.end_flight(1.7e9 + 30)
    text = swarm_toml(1, (0.3,), 2, (0.0, 900.0), history_dir=hdir, predictor="model")
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO.format(scale=1.0))
    sw = InMemorySwarm(loads_config(text, "test.toml", tmp_path), load_scenario(sc), speedup=10.0)
    sw.run(30.0)
    sw.close()
    bad = [ln for ln in sw.lines if "malformed, dropped" in ln]
    assert len(bad) == 2 and "old-1" in bad[0] and "old-2" in bad[1]
    assert not sw.core(1).energy_fit.known
