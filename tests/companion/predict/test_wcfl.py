"""WCFL simulation: drone assignment, current missions revealed node by node, what is scored."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from companion.features.labels import LABEL_EXACT, LABEL_LOWER
from companion.features.vectors import Flight
from companion.predict.predictor import History
from companion.predict.wcfl import (
    WcflConfig,
    assign_drones,
    mission_plan,
    missions,
    ncfl_result,
    new_history,
    pretrain,
    reveal_times,
    scored_history,
    scored_mask,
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
    np.testing.assert_array_equal(scored_mask([f], 3), f.t_s > f.duration_s / 3)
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


LEGS = dataclasses.replace(CFG, protocol="legs")


def _sorties() -> list[Flight]:
    """Seven held-out sorties, listed out of start-time order."""
    return [synthetic_flight(s) for s in (56, 51, 55, 50, 53, 52, 54)]


def test_legs_missions_are_consecutive_sorties_in_start_time_order() -> None:
    plan = mission_plan(_sorties(), 2, 3, "legs")
    names = [[[leg.flight.name for leg in m] for m in batch] for batch in plan]
    assert names == [[["f50", "f51", "f52"], ["f53", "f54", "f55"]], [["f56"]]]
    assert all(leg.after_s == -np.inf and leg.until_s is None for b in plan for m in b for leg in m)


def test_legs_missions_never_mix_aircraft() -> None:
    fl = [dataclasses.replace(f, aircraft=f"d{i % 2}") for i, f in enumerate(_sorties())]
    plan = mission_plan(fl, 5, 3, "legs")
    crafts = [[leg.flight.aircraft for leg in m] for b in plan for m in b]
    assert crafts == [["d0"] * 3, ["d0"], ["d1"] * 3]
    for m in (m for b in plan for m in b):
        starts = [leg.flight.start_utc for leg in m]
        assert starts == sorted(starts)


def test_within_missions_cut_one_flight_at_the_node_times() -> None:
    f = synthetic_flight(3)
    [[legs]] = mission_plan([f], 1, 3, "within")
    t = reveal_times(f, 3)
    assert [(leg.after_s, leg.until_s) for leg in legs] == [
        (-np.inf, t[1]),
        (t[1], t[2]),
        (t[2], None),
    ]
    np.testing.assert_array_equal(scored_mask([f], 3, "within"), f.t_s > t[1])


def test_legs_scores_every_sortie_but_the_first_of_each_mission() -> None:
    tests = _sorties()
    mask = scored_mask(tests, 3, "legs")
    first = {"f50", "f53", "f56"}
    expect = np.concatenate([np.full(f.t_s.size, f.name not in first) for f in tests])
    np.testing.assert_array_equal(mask, expect)


def test_new_history_of_flown_sorties_is_complete_and_within_a_flight_is_censored() -> None:
    a, b = synthetic_flight(50), synthetic_flight(51)
    plan = mission_plan([a, b], 1, 3, "legs")[0][0]
    h = new_history(plan[:2])
    assert h.n == a.t_s.size + b.t_s.size
    assert a.onset_s is not None and b.onset_s is not None
    assert (h.kind[:, 0] == LABEL_EXACT).all()  # both ended with a known onset
    [[legs]] = mission_plan([a], 1, 3, "within")
    part = new_history(legs[:1])
    assert part.n == int((a.t_s <= reveal_times(a, 3)[1]).sum())
    if a.onset_s > reveal_times(a, 3)[1]:
        assert (part.kind[:, 0] == LABEL_LOWER).all()  # not failed yet: only a lower bound


def test_legs_wcfl_predicts_each_sortie_before_flying_it() -> None:
    """The model that predicts sortie 2 of a mission has seen sortie 1 only: changing
    sortie 3 (features and failure) changes nothing before it; changing sortie 1 changes the
    predictions of sorties 2 and 3 (the new history), and the first sorties are NCFL's."""
    tests = _sorties()
    pre = pretrain(_flights(), LEGS, None)
    by = {f.name: i for i, f in enumerate(tests)}
    base = simulate_wcfl(pre, tests, weight=3.0, cfg=LEGS)
    nc = ncfl_result(pre, tests, LEGS)
    np.testing.assert_array_equal(base.scored, nc.scored)
    np.testing.assert_array_equal(base.predictions[~base.scored], nc.predictions[~nc.scored])

    def rows(name: str) -> slice:
        i = by[name]
        start = sum(f.t_s.size for f in tests[:i])
        return slice(start, start + tests[i].t_s.size)

    f52 = tests[by["f52"]]
    changed = list(tests)
    changed[by["f52"]] = dataclasses.replace(f52, x=f52.x + 5.0, onset_s=3.0)
    c = simulate_wcfl(pre, changed, weight=3.0, cfg=LEGS)
    for name in ("f50", "f51", "f53", "f54", "f55", "f56"):
        np.testing.assert_array_equal(c.predictions[rows(name)], base.predictions[rows(name)])
    assert not np.array_equal(c.predictions[rows("f52")], base.predictions[rows("f52")])
    f50 = tests[by["f50"]]
    changed = list(tests)
    changed[by["f50"]] = dataclasses.replace(f50, onset_s=5.0)
    d = simulate_wcfl(pre, changed, weight=3.0, cfg=LEGS)
    assert not np.array_equal(d.predictions[rows("f51")], base.predictions[rows("f51")])
