"""FedAvg strategy: rounds, stale results, failures, quorum, epoch bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest

from companion.fl.strategy import FedAvgStrategy, FitFailure, FitResult


def _w(v: float) -> list[np.ndarray]:
    return [np.full(3, v), np.array([v])]


def test_round_trip_averages_by_samples_and_advances_epochs() -> None:
    s = FedAvgStrategy(_w(0.0), local_epochs=50, new_history_weight=2.0, min_fit_clients=2)
    ins = s.configure_round(["a", "b", "c"])
    assert [i.client_id for i in ins] == ["a", "b", "c"]
    assert all(i.round_id == 1 and i.epochs == 50 and i.epoch_offset == 0 for i in ins)
    assert all(i.new_history_weight == 2.0 for i in ins)
    ins[0].weights[0][:] = 99.0  # instructions are copies
    out = s.aggregate(
        [FitResult(1, "a", _w(1.0), 1.0, 0.5), FitResult(1, "b", _w(3.0), 3.0, 0.7)],
        [FitFailure("c", "timeout")],
    )
    assert out.aggregated and out.used == ("a", "b") and out.failures == {"c": "timeout"}
    assert out.missing == () and out.mean_loss == pytest.approx(0.6)
    np.testing.assert_allclose(s.weights[0], np.full(3, 2.5))
    assert s.epochs_done == 50
    assert s.configure_round(["a"])[0].epoch_offset == 50


def test_stale_results_rejected_and_no_quorum_keeps_weights() -> None:
    s = FedAvgStrategy(_w(1.0), local_epochs=10, min_fit_clients=2)
    s.configure_round(["a", "b"])
    s.configure_round(["a", "b"])
    out = s.aggregate([FitResult(1, "a", _w(5.0), 1.0), FitResult(2, "b", _w(7.0), 1.0)])
    assert not out.aggregated and out.rejected == {"a": "stale round 1"}
    assert out.used == ("b",) and out.missing == ("a",)
    np.testing.assert_array_equal(s.weights[0], np.full(3, 1.0))
    assert s.epochs_done == 0 and len(s.history) == 1


def test_bad_configuration() -> None:
    with pytest.raises(ValueError, match="local_epochs"):
        FedAvgStrategy(_w(0), local_epochs=0)
    with pytest.raises(ValueError, match="distinct"):
        FedAvgStrategy(_w(0), local_epochs=1).configure_round(["a", "a"])


def test_quorum_fraction_is_the_live_rule_and_off_by_default() -> None:
    assert FedAvgStrategy(_w(0), local_epochs=1).quorum(10) == 1
    s = FedAvgStrategy(_w(0), local_epochs=1, min_fit_clients=1, quorum_fraction=0.5)
    assert [s.quorum(n) for n in (1, 2, 3, 5)] == [1, 1, 2, 3]
    s.configure_round(["1", "2", "3"], round_id=7, weights=_w(2.0))
    assert s.round_id == 7
    out = s.aggregate([FitResult(7, "1", _w(4.0), 1.0)])
    assert not out.aggregated and np.allclose(s.weights[0], 2.0)  # 1 of 3 < quorum 2
    s.configure_round(["1", "2", "3"], round_id=8)
    s.admit("9")  # answered without being asked: counted, so quorum is now 2 of 4
    out = s.aggregate([FitResult(8, "1", _w(4.0), 1.0), FitResult(8, "9", _w(6.0), 3.0)])
    assert out.aggregated and out.used == ("1", "9")
    assert np.allclose(s.weights[0], 5.5)


def test_live_round_node_aggregates_through_its_strategy() -> None:
    from companion.fl.round import RoundConfig, RoundNode

    cfg = RoundConfig(node_id=1, peers=(1,), swarm_id=1, key=b"k" * 32, join_wait_s=0.0)
    node = RoundNode(cfg, [np.zeros(2, np.float32)])
    node.handle_timer(0.0)
    r = node.start_round(0.0)
    node.submit_update([np.ones(2, np.float32)], 3, 0.1)
    assert node.strategy.round_id == r and node.strategy.history[-1].used == ("1",)
    assert np.allclose(node.global_weights[0], 1.0)
