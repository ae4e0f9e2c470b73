"""FedAvg aggregation: equals a central weighted average, handles missing and bad clients."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.fl.aggregate import AggregationError, ClientUpdate, fedavg, fedavg_round


def _update(cid: str, value: float, n: float) -> ClientUpdate:
    return ClientUpdate(cid, [np.full((2, 3), value), np.array([value, -value])], n)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-1e3, 1e3, allow_nan=False),
            st.floats(0.5, 1e4, allow_nan=False),
        ),
        min_size=1,
        max_size=8,
    )
)
def test_fedavg_equals_central_weighted_average(pairs: list[tuple[float, float]]) -> None:
    updates = [_update(f"c{i}", v, n) for i, (v, n) in enumerate(pairs)]
    values = np.array([v for v, _ in pairs])
    counts = np.array([n for _, n in pairs])
    expected = float(np.sum(values * counts) / np.sum(counts))
    out = fedavg(updates)
    np.testing.assert_allclose(out[0], np.full((2, 3), expected), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out[1], [expected, -expected], rtol=1e-9, atol=1e-9)


def test_fedavg_of_pooled_data_equals_sample_weighted_mean_of_client_means() -> None:
    rng = np.random.default_rng(0)
    data = [rng.normal(size=(n, 4)) for n in (3, 10, 25)]
    updates = [ClientUpdate(str(i), [d.mean(axis=0)], d.shape[0]) for i, d in enumerate(data)]
    np.testing.assert_allclose(fedavg(updates)[0], np.vstack(data).mean(axis=0))


def test_fedavg_rejects_invalid_input() -> None:
    with pytest.raises(AggregationError, match="no client"):
        fedavg([])
    with pytest.raises(AggregationError, match="shape"):
        fedavg([_update("a", 1, 1), ClientUpdate("b", [np.zeros((3, 2)), np.zeros(2)], 1)])
    with pytest.raises(AggregationError, match="positive"):
        fedavg([_update("a", 1, 0)])


def test_round_handles_missing_duplicate_unknown_and_bad_clients() -> None:
    ref = _update("ref", 0.0, 1).weights
    nan = ClientUpdate("d", [np.full((2, 3), np.nan), np.zeros(2)], 5)
    res = fedavg_round(
        [_update("a", 1.0, 1), _update("b", 4.0, 3), _update("a", 9.0, 1), _update("x", 2, 1), nan],
        expected=["a", "b", "c", "d"],
        reference=ref,
    )
    assert res.used == ("a", "b") and res.missing == ("c",)
    assert res.rejected == {"a": "duplicate update", "x": "unknown client", "d": res.rejected["d"]}
    assert "NaN" in res.rejected["d"]
    assert res.weights is not None and res.total_samples == 4
    np.testing.assert_allclose(res.weights[0], np.full((2, 3), 3.25))


def test_round_without_quorum_returns_no_weights() -> None:
    res = fedavg_round([_update("a", 1.0, 1)], expected=["a", "b", "c"], min_clients=2)
    assert res.weights is None and res.used == ("a",) and res.missing == ("b", "c")
    assert fedavg_round([], expected=["a"]).weights is None
