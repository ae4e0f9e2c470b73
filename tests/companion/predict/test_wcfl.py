"""WCFL simulation: drone assignment, current flights revealed node by node, what is scored."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from companion.features.pipeline import Flight
from companion.predict.predictor import History
from companion.predict.wcfl import (
    WcflConfig,
    assign_drones,
    missions,
    ncfl_result,
    pretrain,
    reveal_times,
    scored_history,
    scored_rows,
    simulate_wcfl,
)
from tests.companion.predict.test_predictor import synthetic_flight

torch.set_num_threads(1)

CFG = WcflConfig(drones=3, nodes=3, pretrain_rounds=4, node_rounds=2, local_epochs=10)


def _flights() -> list[Flight]:
    faults = ["engine"] * 6 + ["rudder"] * 3 + ["no_failure"] * 2
    return [
        synthetic_flight(i, fault, failing=fault != "no_failure") for i, fault in enumerate(faults)
    ]


def _tests() -> list[Flight]:
    return [synthetic_flight(50 + i) for i in range(4)]


def test_assign_drones_disjoint_complete_non_iid() -> None:
    flights = _flights()
    blocks = assign_drones(flights, 3)
    names = [f.name for b in blocks for f in b]
    assert sorted(names) == sorted(f.name for f in flights) and len(set(names)) == len(names)
    assert all(len({f.fault for f in b}) <= 2 for b in blocks)  # contiguous by fault
    for b in blocks:
        assert [f.start_utc for f in b] == sorted(f.start_utc for f in b)


def test_missions_fly_every_held_out_flight_once_at_most_k_at_a_time() -> None:
    tests = [*_tests(), synthetic_flight(60)]
    flown = missions(tests, 3)
    assert [len(m) for m in flown] == [3, 2]
    assert sorted(f.name for m in flown for f in m) == sorted(f.name for f in tests)


def test_scored_rows_are_after_node_1() -> None:
    f = synthetic_flight(3)
    t = reveal_times(f, 3)
    assert t[0] == 0.0 and t[-1] == f.duration_s
    np.testing.assert_array_equal(scored_rows(f, 3), f.t_s > f.duration_s / 3)
    assert scored_history([f], 3).n == int((f.t_s > f.duration_s / 3).sum())


def test_ncfl_is_the_pretrained_model_and_wcfl_starts_from_it() -> None:
    tests = _tests()
    pre = pretrain(_flights(), CFG, scored_history(tests, CFG.nodes))
    assert [e for e, _ in pre.curve] == [0, 10, 20, 30, 40]
    nc = ncfl_result(pre, tests, CFG)
    h = History.from_flights(tests)
    np.testing.assert_array_equal(nc.predictions, pre.model.predict_history(h))
    wc = simulate_wcfl(pre, tests, weight=2.0, cfg=CFG)
    assert [e for e, _ in wc.curve] == [0, 10, 20, 30, 40, 60, 80]
    assert [e for e, _ in nc.curve] == [0, 10, 20, 30, 40, 60, 80]
    # 2 nodes x 2 rounds x 3 drones, one mission of 3 + one of 1 flight
    assert wc.rounds == 2 * 2 * 2 and len(wc.local_round_cpu_s) == 2 * 2 * 2 * 3
    # before node 1 nothing is revealed: WCFL predicts exactly what NCFL predicts
    np.testing.assert_array_equal(wc.predictions[~wc.scored], nc.predictions[~nc.scored])
    assert not np.allclose(wc.predictions[wc.scored], nc.predictions[nc.scored])
    assert (wc.predictions >= 0).all()


def test_wcfl_never_sees_the_unrevealed_rest_of_the_current_flight() -> None:
    """Rows up to node 2 are predicted from what was revealed by node 1: changing the flight
    after node 2 (its features and its failure onset, both still in the future) changes
    nothing before node 2."""
    tests = _tests()
    pre = pretrain(_flights(), CFG, None)
    f = tests[0]
    later = f.t_s > reveal_times(f, CFG.nodes)[2]
    t_later = f.t_s[later]
    assert t_later.size >= 4
    f = dataclasses.replace(f, onset_s=float(t_later[1]))  # the failure is in the future
    changed = dataclasses.replace(
        f, x=np.where(later[:, None], f.x + 5.0, f.x), onset_s=float(t_later[-2])
    )
    a = simulate_wcfl(pre, [f, *tests[1:]], weight=3.0, cfg=CFG)
    b = simulate_wcfl(pre, [changed, *tests[1:]], weight=3.0, cfg=CFG)
    n = f.t_s.size
    np.testing.assert_array_equal(a.predictions[:n][~later], b.predictions[:n][~later])
    np.testing.assert_array_equal(a.predictions[n:], b.predictions[n:])  # other drones too
    assert not np.array_equal(a.predictions[:n][later], b.predictions[:n][later])


def test_weight_zero_ignores_the_current_flights() -> None:
    tests = _tests()
    pre = pretrain(_flights(), CFG, None)
    other = [tests[0], *(dataclasses.replace(f, x=f.x + 1.0, onset_s=5.0) for f in tests[1:])]
    a = simulate_wcfl(pre, tests, weight=0.0, cfg=CFG)
    b = simulate_wcfl(pre, other, weight=0.0, cfg=CFG)
    n = tests[0].t_s.size
    np.testing.assert_allclose(a.predictions[:n], b.predictions[:n], rtol=0, atol=1e-12)
    c = simulate_wcfl(pre, other, weight=2.0, cfg=CFG)
    assert not np.allclose(a.predictions[:n][a.scored[:n]], c.predictions[:n][c.scored[:n]])
