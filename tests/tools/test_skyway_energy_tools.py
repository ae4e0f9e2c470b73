"""``tools.skyway`` and ``tools.energy`` command lines, including their one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.core.energy import PAPER_PROFILE, kmh_to_m_s, min_energy_speed_m_s
from companion.paths import data_dir
from tools import energy, skyway

needs_data = pytest.mark.skipif(not (data_dir() / "skyway").is_dir(), reason="no ../shared/data")


@needs_data
def test_build_is_deterministic_and_matches_default(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert skyway.main(["build", "--out", str(a)]) == 0
    assert skyway.main(["build", "--out", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    committed = Path(skyway.__file__).parent.parent / "companion/data/skyway_manhattan_208.json"
    assert a.read_bytes() == committed.read_bytes()


def test_info_reports_stop_share(capsys: pytest.CaptureFixture[str]) -> None:
    assert skyway.main(["info", "--requests", "300"]) == 0
    out = capsys.readouterr().out
    assert "nodes          208" in out
    line = next(x for x in out.splitlines() if "recharge stop" in x)
    share = float(line.split("stop")[1].split("%")[0])
    assert share >= 50.0


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["info", "--network", "/nonexistent/net.json"], "not found"),
        (["route", "--from", "0", "--to", "9999"], "9999"),
        (["route", "--from", "0", "--to", "5", "--packages", "2.6"], "outside"),
        (["route", "--from", "0", "--to", "5", "--packages", "1,1,1"], "over"),
    ],
)
def test_one_line_errors(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert skyway.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err


def test_malformed_network_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    assert skyway.main(["info", "--network", str(bad)]) == 2
    assert "not JSON" in capsys.readouterr().err


def test_energy_curve(tmp_path: Path) -> None:
    png, js = tmp_path / "c.png", tmp_path / "c.json"
    assert energy.main(["curve", "--profile", "paper", "--out", str(png), "--json", str(js)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(js.read_text())
    assert set(doc["payloads"]) == {"0", "0.5", "1", "1.5", "2", "2.5"}
    assert doc["speed_kmh"][0] == 20.0 and doc["speed_kmh"][-1] == 120.0
    ref = doc["payloads"]["0.5"]["min_energy_speed_kmh"]
    assert ref == pytest.approx(70.0, abs=0.1)
    expected = min_energy_speed_m_s(PAPER_PROFILE, 2.5, kmh_to_m_s(20), kmh_to_m_s(120)) * 3.6
    assert doc["payloads"]["2.5"]["min_energy_speed_kmh"] == pytest.approx(expected, abs=0.01)


def test_energy_bad_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert energy.main(["curve", "--profile", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert "unknown drone profile" in capsys.readouterr().err
