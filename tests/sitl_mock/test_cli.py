"""``sitl-mock`` command line: help, one-line errors, a bounded run that records."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_mock.cli import main
from tests.sitl_mock.swarm_fixture import free_udp_ports

SHOWCASE = Path(__file__).resolve().parents[2] / "sitl_mock" / "scenarios" / "showcase.toml"


def test_help_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--swarm", "--prearm-s", "--no-reposition", "--lenient"):
        assert flag in out


def test_strictness_knobs_reach_the_vehicles() -> None:
    from sitl_mock.cli import build_parser, make_config
    from sitl_mock.server import Swarm

    default = make_config(build_parser().parse_args([]))
    assert (default.strict, default.prearm_s, default.reposition_supported) == (True, 10.0, True)
    cfg = make_config(
        build_parser().parse_args(["--prearm-s", "0", "--no-reposition", "--lenient"])
    )
    v = Swarm(cfg, 1.7e9).vehicles[0]
    assert (v.config.strict, v.config.prearm_s, v.config.reposition_supported) == (
        False,
        0.0,
        False,
    )


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--swarm", "0"], "--swarm must be 1..255"),
        (["--speedup", "-3"], "--speedup"),
        (["--gcs", "tcp:1.2.3.4"], "--gcs must look like"),
        (["--sign-key", "abc"], "--sign-key"),
        (["--network", "/nonexistent.json"], "network file not found"),
        (["--scenario", "/nonexistent.toml"], "scenario file not found"),
        (["--duration", "0"], "--duration must be positive"),
        (["--prearm-s", "-1"], "--prearm-s must be 0..3600"),
    ],
)
def test_bad_arguments_give_one_line_errors(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sitl-mock: error: ") and "\n" not in err
    assert words in err


def test_malformed_scenario_names_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\nseed = 1\n\n[[drone]]\nid = 1\npayload_kg = 'heavy'\n")
    assert main(["--scenario", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"sitl-mock: error: {bad}:6: drone #1: payload_kg must be a number, got 'heavy'"


def test_bounded_run_records_tlogs_and_truth(tmp_path: Path) -> None:
    base = free_udp_ports(5)
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_mock.cli", "--swarm", "5", "--scenario", str(SHOWCASE),
         "--speedup", "50", "--duration", "100", "--base-port", str(base), "--gcs", "none",
         "--record", str(tmp_path), "--status-every", "0", "--autopilot", "px4",
         "--sign-key", "00" * 32],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "5 vehicle(s) (px4)" in proc.stderr and "stopped at t=100" in proc.stderr
    for i in range(1, 6):
        assert (tmp_path / f"vehicle_{i}.tlog").stat().st_size > 1000
    truth = json.loads((tmp_path / "ground_truth.json").read_text())
    drones = {d["sysid"]: d for d in truth["drones"]}
    assert drones[3]["soft_failures"] == [{"time_s": 90.0, "multiplier": 1.8, "source": "scenario"}]
    assert drones[5]["initial_battery_pct"] == 90.0 and drones[5]["link_loss"] == [[120.0, 140.0]]
    assert drones[2]["payload_kg"] == 1.0
