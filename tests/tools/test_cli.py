"""``failsentient COMMAND ...`` runs the same code as ``python -m tools.COMMAND ...``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tools import skyway
from tools.cli import COMMANDS, main


def test_same_output_as_the_module(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["route", "--from", "0", "--to", "85"]
    assert skyway.main(argv) == 0
    direct = capsys.readouterr().out
    assert main(["skyway", *argv]) == 0
    assert capsys.readouterr().out == direct
    assert "85" in direct


def test_errors_name_the_installed_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--speedup", "0"]) == 2
    assert capsys.readouterr().err == "failsentient demo: error: --speedup must be in (0, 100]\n"
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        main(["nope"])
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert f"  {name} " in out
    with pytest.raises(SystemExit):
        main(["experiments", "--help"])
    assert "usage: failsentient experiments" in capsys.readouterr().out


def test_python_m_tools_cli_runs() -> None:
    p = subprocess.run([sys.executable, "-m", "tools.cli", "--version"], capture_output=True,
                       text=True, timeout=60)  # fmt: skip
    assert p.returncode == 0 and p.stdout.startswith("failsentient ")


def test_quiet_silences_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["experiments", "composition", "--requests", "3", "--out", str(tmp_path)]
    assert main(["-q", *argv]) == 0
    assert "requests (" not in capsys.readouterr().err
    assert main(argv) == 0
    assert "composition: 3/3 requests (100%)" in capsys.readouterr().err
