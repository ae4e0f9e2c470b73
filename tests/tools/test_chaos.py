"""``python -m tools.chaos``: the table's structure on a small in-memory subset, the flags.

It does not assert that faults are survived (that is the fixes' tests' job); only that the
fault-free row delivers on time and every row has every column.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import pytest

from tools.chaos.__main__ import main
from tools.chaos.procstat import least_squares_slope, sample
from tools.chaos.table import COLUMNS


def test_a_small_matrix_writes_the_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["--faults", "follower-kill,link-lost", "--out", str(out), "--json",
            str(tmp_path / "t.json")]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].split()[0] == "fault" and len(printed) == 4
    data = json.loads((tmp_path / "t.json").read_text())
    assert [r["fault"] for r in data["rows"]] == ["none", "follower-kill", "link-lost"]
    assert all(set(r) == set(COLUMNS) for r in data["rows"])
    base = data["rows"][0]
    assert base["delivered"] == "yes" and base["on time"] is True
    assert base["history rows lost"] == 0 and base["vs fault-free s"] == 0.0
    md = (out / "chaos.md").read_text()
    assert md.startswith("| fault |") and "`link-lost`" in md
    assert json.loads((out / "chaos.json").read_text())["seed"] == 0


@pytest.mark.parametrize(
    "argv", [["--faults", "nope"], ["--jobs", "0"], ["soak", "--runs", "1"],
             ["--json", "/nonexistent/dir/x.json"]],
)  # fmt: skip
def test_bad_flags_exit_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) if argv[0] == "--faults" else contextlib.nullcontext():
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "tools.chaos" in err[-1] and "error:" in err[-1]


def test_slope_and_proc_sampling() -> None:
    assert least_squares_slope([1.0, 2.0, 3.0]) == pytest.approx(1.0)
    assert least_squares_slope([5.0]) == 0.0
    s = sample(os.getpid())
    assert s is not None and s.rss_mb > 1.0 and s.cpu_s > 0.0
    assert sample(2**22 + 12345) is None
