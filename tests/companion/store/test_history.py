"""Flight history: idempotent inserts, old/new history, and a SIGKILL mid-write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.store.history import EnergySample, FlightHistory, HistoryError

REPO = Path(__file__).resolve().parents[3]
NAMES = ("a", "b", "c")


def test_idempotent_inserts_and_old_new_history(tmp_path: Path) -> None:
    db = tmp_path / "h.sqlite"
    with FlightHistory.open(db, drone_id=2) as h:
        assert h.begin_flight("f1", 0.0)
        h.begin_segment(0, "A", "B", 0.0)
        for t in range(5):
            assert h.add_features(float(t), {"a": t, "b": 2 * t, "c": 0.5})
        assert not h.add_features(3.0, {"a": 99, "b": 99, "c": 99})  # duplicate ignored
        h.set_label(2.0, "soft_failure", 0.0)
        h.set_label(2.0, "soft_failure", 1.0)  # corrected
        h.end_flight(5.0)
    with FlightHistory.open(db, drone_id=2) as h:
        assert h.begin_flight("f2", 100.0)
        assert not h.begin_flight("f2", 100.0)  # resume, not a new flight
        h.begin_segment(1, "B", "C", 100.0)
        h.add_features(100.0, [1.0, 2.0, 3.0], names=NAMES)
        h.add_features(101.0, np.array([4.0, 5.0, 6.0]), names=NAMES)
        assert h.add_energy(EnergySample(100.0, 95.5, voltage_v=15.9, current_a=10.0))
        assert not h.add_energy(EnergySample(100.0, 10.0))
        assert h.add_link_gap(100.2, 105.3) and not h.add_link_gap(100.2, 105.3)
        old, new = h.old_history(), h.new_history()
        assert len(old) == 5 and len(new) == 2
        assert old.x[3].tolist() == [3.0, 6.0, 0.5]
        assert new.x[1].tolist() == [4.0, 5.0, 6.0] and new.segment_id.tolist() == [1, 1]
        both = h.features("all")
        assert both.is_new.sum() == 2
        assert both.sample_weights(3.0).tolist() == [1.0] * 5 + [3.0] * 2
        assert h.features("f1", names=("c", "a")).x[0].tolist() == [0.5, 0.0]
        assert [(lab.t_s, lab.value) for lab in h.labels(kind="soft_failure")] == [(2.0, 1.0)]
        assert h.energy()[0].battery_pct == 95.5
        assert [(g.start_s, g.end_s) for g in h.link_gaps("new")] == [(100.2, 105.3)]
        assert [f.flight_id for f in h.flights()] == ["f1", "f2"]
        assert h.counts()["features"] == 7 and h.last_time_s() == 101.0


def test_errors(tmp_path: Path) -> None:
    db = tmp_path / "h.sqlite"
    with FlightHistory.open(db, drone_id=1) as h:
        with pytest.raises(HistoryError):
            h.add_features(0.0, {"a": 1.0})
        h.begin_flight("f", 0.0)
        with pytest.raises(ValueError):
            h.add_features(0.0, [1.0, 2.0])
        with pytest.raises(ValueError):
            h.add_features(0.0, [1.0, 2.0], names=("a",))
        with pytest.raises(ValueError):
            h.add_link_gap(5.0, 1.0)
    with pytest.raises(HistoryError, match="drone 1"):
        FlightHistory.open(db, drone_id=9)


def test_batch_rolls_back_on_error(tmp_path: Path) -> None:
    with FlightHistory.open(tmp_path / "h.sqlite", drone_id=1) as h:
        h.begin_flight("f", 0.0)
        with pytest.raises(RuntimeError), h.batch():
            h.add_features(0.0, {"a": 1.0})
            raise RuntimeError("boom")
        assert len(h.new_history()) == 0


def _writer(db: Path, start: int, stop: int) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen(
        [sys.executable, "-m", "tests.companion.store._writer", str(db), str(start), str(stop)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )


def _stored_times(db: Path) -> list[int]:
    with FlightHistory.open(db, drone_id=4) as h:
        h.begin_flight("flight-2", 0.0)
        times = [int(t) for t in h.new_history().t_s]
        # features and energy of a second are one transaction: both or neither
        assert [int(e.t_s) for e in h.energy()] == times
        return times


def test_sigkill_mid_write_loses_nothing_committed_duplicates_nothing(tmp_path: Path) -> None:
    db = tmp_path / "drone4.sqlite"
    total = 20_000  # more output than a pipe buffer holds: the writer is alive when killed
    for kill_after in (300, 1500, 4000):
        proc = _writer(db, 0, total)  # every (re)start replays the flight from its beginning
        assert proc.stdout is not None
        committed: list[int] = []
        for line in proc.stdout:
            committed.append(int(line))
            if len(committed) >= kill_after:
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        times = _stored_times(db)
        assert set(committed) <= set(times)  # nothing committed was lost
        assert times == list(range(len(times)))  # no duplicates, no holes
    proc = _writer(db, 0, total)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0
    dup = int(out.strip().splitlines()[-1].split()[1])
    assert dup >= 4000  # replayed samples were recognised, not stored twice
    with FlightHistory.open(db, drone_id=4) as h:
        h.begin_flight("flight-2", 0.0)
        assert [int(t) for t in h.new_history().t_s] == list(range(total))
        assert [int(e.t_s) for e in h.energy()] == list(range(total))
        assert h.counts()["features"] == total == h.counts()["energy"]
