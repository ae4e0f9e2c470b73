"""Energy learning in the companion: the status field, the stored statistics, re-plan rule."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.app.energy_learning import META_PREFIX, fit_moved, read_old_stats
from companion.app.protocol import ProtocolError, Status, decode_status, encode_status
from companion.core.energy_fit import UNKNOWN_FIT, EnergyFit, FitStats
from companion.store.history import FlightHistory

FIT = EnergyFit("scale", 0.42, 0.42, 0.01, 0.01, 40, 400.0, 150.0, 63.0)


def test_status_carries_the_fit_and_older_bodies_still_decode() -> None:
    s = Status(2, 0, "idle", 100.0, True, 12.0, energy_fit=FIT)
    assert decode_status(encode_status(s)) == s
    old = json.loads(encode_status(s))
    del old["energy_fit"]  # a companion from before the energy fit
    assert decode_status(json.dumps(old).encode()).energy_fit is None
    newer = json.loads(encode_status(s))
    newer["energy_fit"]["drag_scale"] = 1.1  # a newer companion's field: ignored
    assert decode_status(json.dumps(newer).encode()).energy_fit == FIT


@pytest.mark.parametrize(
    "bad", [[1.0], {"model": "magic"}, {"model": "scale", "hover_scale": 0}, {"intervals": "x"}]
)
def test_a_malformed_fit_is_a_protocol_error(bad: object) -> None:
    body = json.loads(encode_status(Status(2, 0, "idle", 100.0, True, 12.0)))
    body["energy_fit"] = bad
    with pytest.raises(ProtocolError, match="bad status"):
        decode_status(json.dumps(body).encode())


def test_stored_statistics_of_earlier_flights_add_up_and_bad_ones_are_dropped(
    tmp_path: Path,
) -> None:
    a, b = FitStats(n=3, sum_x=10.0, sum_y=5.0), FitStats(n=2, sum_x=4.0, sum_y=2.0)
    with FlightHistory.open(tmp_path / "d.sqlite", 1) as h:
        for i, value in enumerate([json.dumps(a.to_dict()), "[", json.dumps(b.to_dict())]):
            h.begin_flight(f"f{i}", 1.7e9 + i)
            h.set_meta(META_PREFIX + f"f{i}", value)
            h.end_flight(1.7e9 + i + 0.5)
        h.begin_flight("now", 1.8e9)
        h.set_meta(META_PREFIX + "now", json.dumps(FitStats(n=1).to_dict()))
        old, mine, lines = read_old_stats(h, "now")
        assert old == a + b
        assert mine == FitStats(n=1)
        assert len(lines) == 1 and "flight f1" in lines[0] and "dropped" in lines[0]
        assert read_old_stats(h, "other")[1] is None


def test_the_leader_replans_only_when_the_fit_moved() -> None:
    near = EnergyFit("scale", 0.425, 0.425, 0.01, 0.01, 41, 410.0, 151.0, 64.0)
    assert fit_moved(None, UNKNOWN_FIT)
    assert not fit_moved(FIT, near)
    assert fit_moved(FIT, EnergyFit("scale", 0.5, 0.5, 0.01, 0.01, 50, 500.0, 160.0, 80.0))
    assert fit_moved(UNKNOWN_FIT, FIT)
