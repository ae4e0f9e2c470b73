"""``python -m tools.swarm_demo``: bad flags exit 2 with one line (flights: tests/companion/sim)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.swarm_demo import main


@pytest.mark.parametrize("argv", [["--speedup", "0"], ["--loss", "1.5"]])
def test_bad_flags_exit_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tools.swarm_demo" in err[0]


def test_missing_config_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--config", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
