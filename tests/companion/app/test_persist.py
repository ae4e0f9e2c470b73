"""A restarted companion core gets back what its report needs (rounds, legs, predictions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.app.core import CompanionCore
from companion.app.persist import Persister, note_leg_start
from companion.app.records import RoundRecord
from companion.app.vehicle import Confirmation
from companion.config import SwarmConfig, loads_config
from companion.store.state import StateFile, StateFileError, state_path
from tests.companion._app_harness import swarm_toml


@pytest.fixture(scope="module")
def cfg(tmp_path_factory: pytest.TempPathFactory) -> SwarmConfig:
    tmp = tmp_path_factory.mktemp("persist")
    text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp / "h", predictor="model")
    return loads_config(text, "t.toml", tmp)


def _store(cfg: SwarmConfig, tmp: Path) -> StateFile:
    return StateFile(state_path(tmp, 1), drone_id=1, swarm_id=cfg.swarm_id, flight_id="f")


def test_a_restarted_core_keeps_its_rounds_legs_and_confirmation(
    cfg: SwarmConfig, tmp_path: Path
) -> None:
    a = CompanionCore(cfg, 1, say=lambda s: None)
    a.attach_state(_store(cfg, tmp_path))
    a.rounds += [RoundRecord(1, 0, True, (1, 2), (), 0.4), RoundRecord(2, 18, False, (1,), (2,),
                 0.0, "deadline")]  # fmt: skip
    note_leg_start(a.leg_times, 0, 40.0)
    a.legs_done = 0
    a.prediction_log.append({"leg": 0, "node": 0, "vehicle_s": 40.0, "model": {}})
    a.watch.confirmed = Confirmation(120.0, 1.6, 12)
    a.counters.telemetry = 500
    assert a.persister is not None and a.persister.maybe_save(a, 1.0)
    assert not a.persister.maybe_save(a, 1.1)  # nothing changed
    lines: list[str] = []
    b = CompanionCore(cfg, 1, say=lines.append)
    b.attach_state(_store(cfg, tmp_path))
    rep = b.report()
    assert [r["round_no"] for r in rep["rounds"]] == [1, 2]
    assert rep["starts"] == 2 and rep["counters"]["telemetry"] == 500
    assert rep["model_predictions_used"] == a.prediction_log
    assert b.watch.confirmed == a.watch.confirmed
    assert b.statuses == {} and "2 federated rounds (1 completed)" in lines[0]
    note_leg_start(b.leg_times, 0, 55.0)  # the interrupted leg resumed: one entry
    assert b.leg_times == [{"leg": 0, "start_vehicle_s": 40.0, "resumed_vehicle_s": [55.0]}]


def test_counters_alone_are_saved_at_most_every_few_seconds(
    cfg: SwarmConfig, tmp_path: Path
) -> None:
    a = CompanionCore(cfg, 1, say=lambda s: None)
    store = _store(cfg, tmp_path)
    a.attach_state(store)
    p = a.persister
    assert p is not None and p.maybe_save(a, 0.0)
    a.counters.telemetry += 1
    assert not p.maybe_save(a, 1.0)
    assert p.maybe_save(a, 6.0) and store.saves == 2


def test_a_state_with_a_bad_field_is_one_line(cfg: SwarmConfig, tmp_path: Path) -> None:
    store = _store(cfg, tmp_path)
    store.save({"plan": {"leader": "x"}})
    with pytest.raises(StateFileError, match="bad field"):
        CompanionCore(cfg, 1, say=lambda s: None).attach_state(store)


def test_a_failing_store_is_said_once_and_the_core_goes_on(cfg: SwarmConfig) -> None:
    class Full:
        def load(self) -> None:
            return None

        def save(self, state: dict[str, object]) -> None:
            raise OSError(28, "No space left on device")

    lines: list[str] = []
    a = CompanionCore(cfg, 1, say=lines.append)
    a.attach_state(Full())
    p = a.persister
    assert isinstance(p, Persister)
    assert not p.maybe_save(a, 0.0)
    a.legs_done = 1
    assert not p.maybe_save(a, 1.0)
    assert sum("state not saved" in ln for ln in lines) == 1
