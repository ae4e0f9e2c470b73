"""A history file that cannot be used: refused in one line, never deleted or overwritten."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

import pytest

from companion.fl.replay import ReplayState
from companion.store.history import FlightHistory, HistoryFileError
from companion.store.replay_store import HistoryReplayStore


def _filled(path: Path, swarm_id: int | None = 7) -> None:
    with FlightHistory.open(path, 1, swarm_id=swarm_id) as h:
        h.begin_flight("f", 0.0)
        with h.batch():
            for t in range(3000):
                h.add_features(float(t), {"a": float(t), "b": 1.0})


def _refused(path: Path, match: str) -> None:
    before = path.read_bytes()
    with pytest.raises(HistoryFileError, match=match) as info:
        FlightHistory.open(path, 1, swarm_id=7)
    line = str(info.value)
    assert "\n" not in line and str(path) in line and "mv " in line
    assert path.read_bytes() == before  # the user's file is left as it was


def test_random_bytes_are_refused(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    db.write_bytes(os.urandom(8192))
    _refused(db, "not a usable history database")


def test_truncated_database_is_refused(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    _filled(db)
    db.write_bytes(db.read_bytes()[: 3 * 4096 + 100])
    _refused(db, "not a usable history database")


def test_corrupted_pages_are_refused(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    _filled(db)
    data = bytearray(db.read_bytes())
    for i in range(4096 * 2, len(data) - 4096, 4096):
        data[i : i + 64] = os.urandom(64)  # the page headers of every b-tree page
    db.write_bytes(bytes(data))
    _refused(db, "not a usable history database")


def test_swarm_is_recorded_and_another_swarm_is_refused(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    with FlightHistory.open(db, 1, swarm_id=7) as h:
        assert h.meta("swarm_id") == "7" and h.meta("drone_id") == "1"
    before = db.read_bytes()
    with pytest.raises(HistoryFileError) as info:
        FlightHistory.open(db, 1, swarm_id=8)
    msg = str(info.value)
    assert f"{db} is the history of swarm 7" in msg and "swarm is 8" in msg
    assert db.read_bytes() == before
    with FlightHistory.open(db, 1, swarm_id=7) as h:  # its own swarm still opens
        assert h.meta("swarm_id") == "7"


def test_old_database_without_swarm_is_migrated(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    with FlightHistory.open(db, 1) as h:  # as before: no swarm recorded
        h.begin_flight("f", 0.0)
        assert h.meta("swarm_id") is None
    with FlightHistory.open(db, 1, swarm_id=9) as h:
        assert h.meta("swarm_id") == "9" and [f.flight_id for f in h.flights()] == ["f"]
    with pytest.raises(HistoryFileError, match="swarm 9"):
        FlightHistory.open(db, 1, swarm_id=10)


def test_replay_state_round_trips_and_a_bad_row_is_one_line(tmp_path: Path) -> None:
    db = tmp_path / "drone1.sqlite"
    with FlightHistory.open(db, 1, swarm_id=7) as h:
        store = HistoryReplayStore(h)
        assert store.load() is None
        store.save(ReplayState(5 << 16, {2: 3 << 16, 3: 4 << 16}))
    with FlightHistory.open(db, 1, swarm_id=7) as h:
        got = HistoryReplayStore(h).load()
        assert got is not None and got.epoch == 5 << 16
        assert dict(got.peers) == {2: 3 << 16, 3: 4 << 16}
        h.set_meta("fl_replay", "{not json")
        with pytest.raises(HistoryFileError, match="fl_replay"):
            HistoryReplayStore(h).load()
    sqlite3.connect(db).close()
