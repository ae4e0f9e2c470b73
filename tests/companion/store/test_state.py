"""The companion's JSON state file: atomic replace, refuses foreign or garbage files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.store.state import StateFile, StateFileError, state_path


def _file(tmp: Path, **kw: object) -> StateFile:
    args: dict[str, object] = {"drone_id": 2, "swarm_id": 7, "flight_id": "req1-d2"} | kw
    return StateFile(state_path(tmp, 2), **args)  # type: ignore[arg-type]


def test_round_trip_and_non_finite_floats_become_null(tmp_path: Path) -> None:
    f = _file(tmp_path)
    assert f.load() is None
    f.save({"rounds": [{"ok": True}], "x": float("nan")})
    assert f.load() == {"rounds": [{"ok": True}], "x": None}
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed over


def test_a_crash_before_the_rename_keeps_the_old_state(tmp_path: Path) -> None:
    f = _file(tmp_path)
    f.save({"n": 1})
    (tmp_path / f".{f.path.name}.tmp").write_bytes(b'{"half')  # a write killed mid-way
    assert f.load() == {"n": 1}
    f.save({"n": 2})
    assert f.load() == {"n": 2}


def test_another_flights_state_is_ignored(tmp_path: Path) -> None:
    _file(tmp_path).save({"n": 1})
    assert _file(tmp_path, flight_id="req2-d2").load() is None


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"\xff\xfe garbage", "not a companion state file"),
        (b"[1, 2]", "not a companion state file"),
        (b"{}", "not a companion state file"),
    ],
)
def test_a_bad_file_is_one_line_naming_it(tmp_path: Path, content: bytes, match: str) -> None:
    f = _file(tmp_path)
    f.path.write_bytes(content)
    with pytest.raises(StateFileError, match=match) as info:
        f.load()
    assert str(f.path) in str(info.value) and "\n" not in str(info.value)


def test_a_file_of_another_drone_or_swarm_is_refused(tmp_path: Path) -> None:
    _file(tmp_path).save({})
    with pytest.raises(StateFileError, match="belongs to swarm 7, not 8"):
        _file(tmp_path, swarm_id=8).load()
    with pytest.raises(StateFileError, match="belongs to drone 2, not 3"):
        _file(tmp_path, drone_id=3).load()
    doc = json.loads(state_path(tmp_path, 2).read_text())
    assert doc["version"] == 1 and doc["flight_id"] == "req1-d2"


def test_companion_run_with_a_garbage_state_file_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from companion.cli import main
    from tests.companion._app_harness import swarm_toml

    cfg = tmp_path / "swarm.toml"
    cfg.write_text(swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                              predictor="model"))  # fmt: skip
    bad = state_path(tmp_path / "h", 1)
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"\x00\x01 not json")
    assert main(["run", "--config", str(cfg), "--drone", "1", "--timeout", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "not a companion state file" in err[0]
