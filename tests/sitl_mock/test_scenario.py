"""Scenario files: parsing, one-line errors naming file and line, ground truth."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl_mock.scenario import GroundTruth, ScenarioError, load_scenario, loads_scenario

SHOWCASE = Path(__file__).resolve().parents[2] / "sitl_mock" / "scenarios" / "showcase.toml"


def test_showcase_scenario_has_five_drones_one_soft_failure() -> None:
    s = load_scenario(SHOWCASE)
    assert sorted(s.drones) == [1, 2, 3, 4, 5]
    failing = [d for d in s.drones.values() if d.soft_failure is not None]
    assert len(failing) == 1 and failing[0].soft_failure is not None
    assert failing[0].soft_failure.multiplier > 1.0
    assert s.drone(5).link_down(130.0) and not s.drone(5).link_down(150.0)


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("[swarm]\nseed = 'x'\n", 2, "seed must be an integer"),
        ("[swarm]\nseed = 1\n[[drone]]\nid = 1\npayload_kg = 9.0\n", 5, "payload_kg"),
        ("[[drone]]\nid = 1\n[[drone]]\nid = 1\n", 4, "listed twice"),
        ("[[drone]]\nid = 2\n[drone.soft_failure]\nat_s = 5\n", 3, "multiplier"),
        ("[[drone]]\nid = 2\n[drone.soft_failure]\nat_s = 5\nmultiplier = 0.5\n", 5, "outside"),
        ("[[drone]]\nid = 1\n[[drone.link_loss]]\nstart_s = 5\nend_s = 2\n", 5, "after"),
        ("[swarm]\nspeed = 3\n", 2, "unknown key 'speed'"),
        ("[swarm]\nseed = = 3\n", 2, "TOML syntax error"),
        ("[swarm]\nprofile = 'zeppelin'\n", 2, "unknown profile"),
        ("drone = [1, 2]\n", 1, "must be a table"),
        ("swarm = 3\n", 1, "[swarm] must be a table"),
        ("[[drone]]\nid = 1\nsoft_failure = 3\n", 3, "soft_failure must be a table"),
    ],
)
def test_malformed_scenario_one_line_error(text: str, line: int, words: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        loads_scenario(text, "bad.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"bad.toml:{line}: "), msg
    assert words in msg


def test_unknown_start_node_names_line(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text("[[drone]]\nid = 1\nstart_node = 999\n")
    s = load_scenario(p)
    with pytest.raises(ScenarioError, match=rf"^{p}:3: drone 1: start_node 999"):
        s.check_nodes({0, 1, 2})


def test_builtin_scenario_by_name() -> None:
    assert load_scenario("showcase").drones == load_scenario(SHOWCASE).drones


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario("/nonexistent/x.toml")


def test_ground_truth_battery_crossings_and_failures() -> None:
    s = loads_scenario("", "empty.toml")
    gt = GroundTruth(s, "paper")
    gt.add_drone(1, 0.5, 0, 100.0)
    gt.battery(1, 1.0, 95.0)
    gt.battery(1, 2.0, 79.0)  # crosses 90 and 80 at once
    gt.battery(1, 3.0, 100.0)  # charged
    gt.battery(1, 4.0, 89.0)
    gt.soft_failure(1, 2.5, 1.8, "scenario")
    gt.hard_failure(1, 9.0, "battery empty")
    doc = json.loads(gt.dumps())
    d = doc["drones"][0]
    assert [(c["level_pct"], c["time_s"]) for c in d["battery_crossings"]] == [
        (90.0, 2.0),
        (80.0, 2.0),
        (90.0, 4.0),
    ]
    assert d["soft_failures"] == [{"time_s": 2.5, "multiplier": 1.8, "source": "scenario"}]
    assert d["hard_failure_s"] == 9.0


_keys = st.sampled_from(
    ["seed", "profile", "start_node", "wind_north_m_s", "id", "payload_kg", "battery_pct",
     "at_s", "multiplier", "start_s", "end_s", "soft_failure", "link_loss", "drone", "x"]
)  # fmt: skip
_values = st.one_of(
    st.integers(-5, 300).map(str),
    st.floats(-1e3, 1e3, allow_nan=False).map(repr),
    st.sampled_from(["'paper'", "'x'", "true", "[1, 2]", "{a = 1}", "nan", "inf", "[]", "="]),
)
_headers = st.sampled_from(
    ["[swarm]", "[[drone]]", "[drone.soft_failure]", "[[drone.link_loss]]", "[drone]", "[x]"]
)
_lines = st.one_of(st.tuples(_keys, _values).map(lambda kv: f"{kv[0]} = {kv[1]}"), _headers)


@settings(max_examples=300, deadline=None)
@given(st.lists(_lines, max_size=15))
def test_any_scenario_text_parses_or_fails_on_one_line(lines: list[str]) -> None:
    text = "\n".join(lines) + "\n"
    try:
        loads_scenario(text, "f.toml")
    except ScenarioError as exc:
        msg = str(exc)
        assert re.match(r"^f\.toml:\d+: \S", msg) and "\n" not in msg, msg


def test_a_scenario_brown_out_reboots_the_autopilot() -> None:
    from sitl_mock.scenario import loads_scenario
    from tests.sitl_mock.helpers import Gcs, make_vehicle

    s = loads_scenario("[[drone]]\nid = 1\nreboot_at_s = 5\n", "b.toml")
    v, _ = make_vehicle(spec=s.drone(1))
    gcs = Gcs(v)
    msgs = gcs.run(8.0)
    boot_ms = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    assert max(boot_ms) > 4_500 and boot_ms[-1] < 3_100 and v.reboots == 1


def test_a_drone_power_scale_multiplies_its_draw_and_is_checked() -> None:
    from sitl_mock.scenario import loads_scenario
    from tests.sitl_mock.helpers import make_vehicle

    s = loads_scenario("[[drone]]\nid = 1\npower_scale = 0.5\n[[drone]]\nid = 2\n", "p.toml")
    assert s.drone(1).power_scale == 0.5 and s.drone(2).power_scale == 1.0
    half, _ = make_vehicle(spec=s.drone(1))
    full, _ = make_vehicle(spec=s.drone(2))
    assert half._flight_power_w() == pytest.approx(0.5 * full._flight_power_w())
    for bad in ("0", "-1", "25", '"x"'):
        with pytest.raises(ScenarioError, match="power_scale"):
            loads_scenario(f"[[drone]]\nid = 1\npower_scale = {bad}\n", "p.toml")
