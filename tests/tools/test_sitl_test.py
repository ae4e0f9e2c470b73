"""``python -m tools.sitl_test``: the skip line, one-line errors, and (only when ``ARDUCOPTER``
names a binary) one real flight on loopback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tools.sitl_test import SKIP_LINE, main

REPO = Path(__file__).resolve().parents[2]
ARDUCOPTER = os.environ.get("ARDUCOPTER", "")
SITL_DEFAULTS = os.environ.get("SITL_DEFAULTS", "")


def test_without_a_binary_it_says_skipped_and_succeeds(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ARDUCOPTER", raising=False)
    assert main([]) == 0
    assert capsys.readouterr().out == SKIP_LINE + "\n"


def test_make_sitl_test_without_arducopter_prints_one_line_and_exits_0() -> None:
    env = {k: v for k, v in os.environ.items() if k != "ARDUCOPTER"}
    p = subprocess.run(
        ["make", "--no-print-directory", "sitl-test", "ARDUCOPTER="],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines() == [SKIP_LINE]


@pytest.mark.parametrize(
    ("argv", "what"),
    [
        (["--drones", "0"], "--drones"),
        (["--speedup", "0"], "--speedup"),
        (["--flights", "0"], "--flights"),
        (["--first-instance", "39", "--drones", "2"], "--first-instance"),
    ],
)
def test_bad_flags_exit_2_with_one_line(
    argv: list[str], what: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tools.sitl_test: error:" in err[0] and what in err[0]


def test_a_binary_that_is_not_executable_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = tmp_path / "arducopter"
    fake.write_text("not a program")
    assert main(["--arducopter", str(fake), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not an executable file" in err[0]


@pytest.mark.skipif(not ARDUCOPTER, reason="set ARDUCOPTER=/path/to/arducopter to fly real SITL")
def test_one_companion_flies_node_0_to_18_on_real_sitl(tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "tools.sitl_test", "--arducopter", ARDUCOPTER,
            "--drones", "1", "--timeout", "240", "--run-dir", str(tmp_path), "-q"]  # fmt: skip
    if SITL_DEFAULTS:
        argv += ["--defaults", SITL_DEFAULTS]
    p = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=300, check=False)
    summary = json.loads((tmp_path / "n1" / "summary.json").read_text())
    (drone,) = summary["drones"]
    assert drone["heartbeats"] > 0, "the watcher never heard the SITL on SERIAL1"
    assert p.returncode == 0, drone["reason"]
    assert drone["landing_error_m"] <= 5.0


FAKE_SITL = """#!{python}
import os, sys, time
open("pid", "w").write(str(os.getpid()))
print("Serial port 0 on TCP port 5930")
print("Waiting for connection ....", flush=True)
time.sleep(60)
"""


def test_a_run_without_a_flight_is_judged_and_every_process_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import tools.sitl_test as harness

    fake = tmp_path / "arducopter"
    fake.write_text(FAKE_SITL.format(python=sys.executable))
    fake.chmod(0o755)
    said = "drone 1: MAV_CMD_NAV_TAKEOFF (22) failed: FAILED by the vehicle after 1 attempt"
    monkeypatch.setattr(
        harness, "companion_argv", lambda *a: [sys.executable, "-c", f"print({said!r})"]
    )
    run = tmp_path / "run"
    code = main(["--arducopter", str(fake), "--first-instance", "17", "--timeout", "30",
                 "--settle-s", "0", "--run-dir", str(run), "-q"])  # fmt: skip
    assert code == 1
    summary = json.loads((run / "n1" / "summary.json").read_text())
    (drone,) = summary["drones"]
    assert summary["ok"] is False and summary["n_drones"] == 1
    assert drone["reason"].startswith("drone 1 never departed: NAV_TAKEOFF FAILED x1; ")
    assert "the watcher never heard the vehicle" in drone["reason"]
    assert "SYSID_THISMAV 1" in (run / "n1" / "sitl17" / "defaults.parm").read_text()
    assert 'vehicle = "tcp:127.0.0.1:5930"' in (run / "n1" / "swarm.toml").read_text()
    pid = int((run / "n1" / "sitl17" / "pid").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # stopped and reaped
    assert "never departed" in capsys.readouterr().out
