"""``python -m tools.demo``: the live demo pipeline end to end (a shortened two-drone scenario:
real sitl-mock, companion and groundlink subprocesses), its report, ports and errors."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.config import load_config
from sitl_mock.cli import build_parser as mock_parser
from sitl_mock.cli import make_config
from sitl_mock.scenario import load_scenario, resolve_scenario
from tools._cli import ToolError
from tools.demo import (
    DEFAULT_CONFIG,
    DEFAULT_SCENARIO,
    build_parser,
    check_payloads,
    label_vehicle_clock,
    last_monitor_view,
    main,
    want_tui,
    write_run_config,
)
from tools.demo_ports import choose_offset

REPO = Path(__file__).resolve().parents[2]

SCENARIO = """
format = "sitl-mock-scenario/1"
[swarm]
seed = 2
start_node = 0
[[drone]]
id = 1
payload_kg = 0.3
[drone.soft_failure]
at_s = 20.0
multiplier = 1.7
[[drone]]
id = 2
payload_kg = 0.4
"""

CONFIG = """
[swarm]
id = 5
key = "0f0e0d0c0b0a09080706050403020100"
composer = "heuristic"
predictor = "model"
scenario = "scenario.toml"
gcs = "udpout:127.0.0.1:14550"
cruise_alt_m = 10
history_dir = "history"
telemetry_hz = 1
[request]
source = 0
destination = 2
window_start_s = 30
window_end_s = 400
[[drone]]
id = 1
payload_kg = 0.3
vehicle = "udpin:127.0.0.1:14540"
peer = "127.0.0.1:15540"
[[drone]]
id = 2
payload_kg = 0.4
vehicle = "udpin:127.0.0.1:14541"
peer = "127.0.0.1:15541"
"""


def test_demo_runs_end_to_end_and_writes_the_report(tmp_path: Path) -> None:
    (tmp_path / "scenario.toml").write_text(SCENARIO)
    cfg = tmp_path / "swarm.toml"
    cfg.write_text(CONFIG)
    run_dir = tmp_path / "run"
    argv = [sys.executable, "-m", "tools.demo", "--config", str(cfg), "--scenario",
            str(tmp_path / "scenario.toml"), "--speedup", "20", "--timeout", "90",
            "--run-dir", str(run_dir), "--monitor"]  # fmt: skip
    p = subprocess.run(argv, capture_output=True, text=True, timeout=150, cwd=REPO)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    out = p.stdout
    assert "DELIVERY REPORT" in out and "route: 0 - 2" in out
    assert "success: yes" in out
    # no terminal here: --monitor falls back to the plain view, and says so
    assert "--monitor needs a terminal" in out and (run_dir / "monitor.log").is_file()
    # one labelled mission clock: its origin is stated, the mock's times are labelled
    assert "mission clock: T+0 s is the request's time 0" in out
    assert "mission clock starts: T+0 s = vehicle clock" in out
    assert " t=" not in out and "vehicle clock" in out
    assert re.search(r"landed at node 2 at T\+\d+ s", out)
    # old history was seeded, and the offline simulator fed the leader's predictions agrees
    assert "old history: 4 earlier flights per drone" in out
    assert "offline simulator fed the same predictions: same route and decisions: yes" in out
    rep = json.loads((run_dir / "report.json").read_text())
    assert rep["success"] and rep["route"] == [0, 2] and rep["stops"] == 0
    assert rep["legs"][0]["decision"] in ("maintain", "slow_down", "speed_up")
    leg = rep["legs"][0]
    assert leg["reason_parsed"]["action"] in ("maintain", "slow", "speed_up")
    assert leg["reason_parsed"]["speed_kmh"] == round(leg["phases"][-1][1] * 3.6)
    assert len(leg["statustext"]) <= 50 and leg["statustext"].startswith("D")
    assert leg["takeoff_mission_s"] is not None and leg["landed_mission_s"] is not None
    assert rep["mission_clock"]["t0_vehicle_s"] == rep["t0_vehicle_s"] > 0
    # every drone waited for its vehicle's readiness before the departure, none stopped
    assert rep["abort"] is None and sorted(rep["readiness"]) == ["1", "2"]
    for rd in rep["readiness"].values():
        assert [w["why"] for w in rd["waits_s"]] == ["departure"] and rd["stopped"] is None
    assert rep["meta"]["scenario"] == str(tmp_path / "scenario.toml")
    assert rep["drones"][0]["true_soft_failure_vehicle_s"] == 20.0
    d1 = rep["drones"][0]
    assert d1["true_soft_failure_mission_s"] is not None and d1["true_multiplier"] == 1.7
    for i in (1, 2):
        tlog = run_dir / "tlogs" / f"vehicle_{i}.tlog"
        assert tlog.is_file() and tlog.stat().st_size > 1000
        assert (run_dir / f"companion{i}.json").is_file()
    assert (run_dir / "tlogs" / "ground_truth.json").is_file()
    mon = (run_dir / "monitor.log").read_text()
    assert "companion" in mon or "sys 1" in mon  # the ground monitor saw the swarm


def test_run_config_rewrites_ports_history_and_scenario(tmp_path: Path) -> None:
    dst = tmp_path / "swarm.toml"
    scen = DEFAULT_SCENARIO
    write_run_config(DEFAULT_CONFIG, dst, 1000, tmp_path, scen)
    cfg = load_config(dst)
    assert cfg.drone(1).vehicle == "udpin:127.0.0.1:15540"
    assert cfg.drone(5).peer == ("127.0.0.1", 16544)
    assert cfg.gcs == "udpout:127.0.0.1:15550"
    assert cfg.history_dir == tmp_path / "history" and cfg.scenario == scen


def test_sitl_mock_scenario_demo_is_the_demos_scenario() -> None:
    # one file: the demo's default and what `sitl-mock --scenario demo` loads
    assert build_parser().parse_args([]).scenario == DEFAULT_SCENARIO
    assert resolve_scenario("demo") == DEFAULT_SCENARIO
    mock = make_config(mock_parser().parse_args(["--swarm", "5", "--scenario", "demo"]))
    assert mock.scenario == load_scenario(DEFAULT_SCENARIO)
    # and it carries the demo configuration's payloads
    cfg = load_config(DEFAULT_CONFIG)
    assert [mock.scenario.drone(d.drone_id).payload_kg for d in cfg.drones] == [
        d.payload_kg for d in cfg.drones
    ]
    assert cfg.scenario is not None and cfg.scenario.resolve() == DEFAULT_SCENARIO.resolve()
    check_payloads(DEFAULT_CONFIG, DEFAULT_SCENARIO)
    sf = mock.scenario.drone(3).soft_failure
    assert sf is not None and sf.at_s == 260.0 and sf.multiplier == 1.8


def test_payload_mismatch_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = tmp_path / "other.toml"
    other.write_text(DEFAULT_SCENARIO.read_text().replace("payload_kg = 0.6", "payload_kg = 0.9"))
    assert main(["--scenario", str(other), "--run-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "drone 3 carries 0.6 kg" in err and "0.9 kg" in err and "\n" not in err


def test_mock_times_are_labelled_as_the_vehicle_clock() -> None:
    line = "t=  150.0s | #1 LAND 12m 52%"
    assert label_vehicle_clock(line, None) == "vehicle clock 150 s | #1 LAND 12m 52%"
    assert label_vehicle_clock(line, 8.4) == "vehicle clock 150 s = T+142 s | #1 LAND 12m 52%"
    assert label_vehicle_clock("stopped at t=648.5s; 3 sent", 8.5).startswith(
        "stopped at vehicle clock 648 s = T+640 s"
    )


def test_live_monitor_only_in_a_terminal() -> None:
    assert want_tui(True, True, True, "xterm-256color") is None
    assert "needs a terminal" in str(want_tui(True, False, True, "xterm"))
    assert "needs a terminal" in str(want_tui(True, True, False, "xterm"))
    assert "dumb" in str(want_tui(True, True, True, "dumb"))
    assert want_tui(False, True, True, "xterm") is not None  # the default stays plain


def test_taken_port_gives_a_clear_error() -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        with pytest.raises(ToolError, match="in use"):
            choose_offset(1, port - 14540)
    finally:
        s.close()


def test_bad_arguments_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--speedup", "0"]) == 2
    assert "--speedup" in capsys.readouterr().err
    assert main(["--config", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\nkey = 3\n")
    assert main(["--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "swarm.key" in err and len(err.strip().splitlines()) == 1


def _children(parent: int) -> list[int]:
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", encoding="utf-8") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == parent and fields[0] != "Z":
            pids.append(int(d))
    return pids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc to look for leftovers")
def test_ctrl_c_stops_every_child(tmp_path: Path) -> None:
    (tmp_path / "scenario.toml").write_text(SCENARIO)
    cfg = tmp_path / "swarm.toml"
    cfg.write_text(CONFIG)
    run_dir = tmp_path / "interrupted"
    argv = [sys.executable, "-m", "tools.demo", "--config", str(cfg), "--scenario",
            str(tmp_path / "scenario.toml"), "--speedup", "1", "--timeout", "90",
            "--run-dir", str(run_dir)]  # fmt: skip
    # real time (x1): the delivery cannot finish before the interrupt, even on a loaded machine
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         cwd=REPO)  # fmt: skip
    assert p.stdout is not None
    seen = []
    deadline = time.monotonic() + 60.0
    for line in p.stdout:
        seen.append(line)
        if "flying" in line or time.monotonic() > deadline:
            break
    assert any("flying" in ln for ln in seen), seen
    kids = _children(p.pid)
    assert len(kids) >= 4  # monitor, two companions, the mock
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 130, out[-2000:]
    assert "DELIVERY REPORT" in out  # whatever was done is still reported
    assert (run_dir / "report.json").is_file()
    end = time.monotonic() + 10.0
    while any(_alive(k) for k in kids) and time.monotonic() < end:
        time.sleep(0.2)
    assert [k for k in kids if _alive(k)] == []


def test_last_monitor_view_starts_at_the_header() -> None:
    lines = [
        "  sys  mode  arm",
        "    1  LAND  dis",
        "12:00:00 T+1 s sys 1 vehicle INFO hello",
        "  sys  mode  arm",
        "    1  LAND  dis",
        "    2  LAND  dis",
        "  swarm: 2 vehicles",
        "groundlink monitor: interrupted",
    ]
    assert last_monitor_view(lines) == lines[3:7]
