"""WCFL simulation: drone assignment, NCFL vs WCFL mechanics, curves."""

from __future__ import annotations

import numpy as np
import torch

from companion.predict.predictor import History, concat
from companion.predict.wcfl import WcflConfig, assign_drones, simulate
from tests.companion.predict.test_predictor import synthetic_flight

torch.set_num_threads(1)


def _flights() -> list:  # type: ignore[type-arg]
    faults = ["engine"] * 6 + ["rudder"] * 3 + ["no_failure"] * 2
    return [
        synthetic_flight(i, fault, failing=fault != "no_failure") for i, fault in enumerate(faults)
    ]


def test_assign_drones_disjoint_complete_non_iid() -> None:
    flights = _flights()
    blocks = assign_drones(flights, 3)
    names = [f.name for b in blocks for f in b]
    assert sorted(names) == sorted(f.name for f in flights) and len(set(names)) == len(names)
    assert all(len({f.fault for f in b}) <= 2 for b in blocks)  # contiguous by fault
    for b in blocks:
        assert [f.start_utc for f in b] == sorted(f.start_utc for f in b)


def test_simulation_curves_and_ncfl_ignores_new_history() -> None:
    flights = _flights()
    test = concat([History.from_flight(synthetic_flight(50 + i)) for i in range(3)])
    cfg = WcflConfig(drones=3, nodes=2, rounds_per_stage=2, local_epochs=10)
    ncfl_a = simulate(flights, test, weight=1.0, continual=False, cfg=cfg)
    ncfl_b = simulate(flights, test, weight=5.0, continual=False, cfg=cfg)
    np.testing.assert_array_equal(ncfl_a.predictions, ncfl_b.predictions)
    wcfl = simulate(flights, test, weight=2.0, continual=True, cfg=cfg)
    assert [e for e, _ in wcfl.curve] == [0, 10, 20, 30, 40, 50, 60]
    assert wcfl.rounds == 6 and len(wcfl.local_round_cpu_s) == 18
    assert wcfl.predictions.shape == (test.n, 2) and (wcfl.predictions >= 0).all()
    assert not np.array_equal(wcfl.predictions, ncfl_a.predictions)
    assert wcfl.curve[-1][1] < wcfl.curve[0][1]  # training helps on held-out flights
