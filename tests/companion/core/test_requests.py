"""Request generation and validation."""

from __future__ import annotations

import pytest

from companion.core.energy import PAPER_PROFILE
from companion.core.model import DeliveryWindow, Request
from companion.core.requests import (
    RequestError,
    RequestParams,
    generate_requests,
    needs_recharge,
    nominal_delivery_s,
    validate_request,
)
from companion.core.skyway import default_network

NET = default_network()


def test_default_requests() -> None:
    reqs = generate_requests(NET, PAPER_PROFILE)
    assert len(reqs) == 1700
    for r in reqs:
        assert 1 <= len(r.packages_kg) <= 5
        assert r.total_payload_kg <= 2.5 + 1e-9
        assert r.source_node != r.destination_node
        assert 0 < r.window.start_s < r.window.end_s
        validate_request(NET, PAPER_PROFILE, r)
    share = sum(needs_recharge(NET, PAPER_PROFILE, r) for r in reqs) / len(reqs)
    assert share >= 0.5


def test_seeded() -> None:
    a = generate_requests(NET, PAPER_PROFILE, RequestParams(n_requests=20, seed=5))
    b = generate_requests(NET, PAPER_PROFILE, RequestParams(n_requests=20, seed=5))
    c = generate_requests(NET, PAPER_PROFILE, RequestParams(n_requests=20, seed=6))
    assert a == b and a != c


def test_window_brackets_nominal() -> None:
    r = generate_requests(NET, PAPER_PROFILE, RequestParams(n_requests=1, seed=3))[0]
    path = NET.shortest_path(r.source_node, r.destination_node)
    nominal = nominal_delivery_s(NET, PAPER_PROFILE, path, r.packages_kg)
    assert r.window.start_s < nominal < r.window.end_s


@pytest.mark.parametrize(
    ("packages", "problem"),
    [
        ((), "no packages"),
        ((3.0,), "outside"),
        ((0.9, 0.9, 0.9), "over"),
        ((0.1,) * 6, "at most 5"),
    ],
)
def test_impossible_payloads(packages: tuple[float, ...], problem: str) -> None:
    r = Request(1, 0, 5, packages, DeliveryWindow(0.0, 10.0))
    with pytest.raises(RequestError, match=problem):
        validate_request(NET, PAPER_PROFILE, r)


def test_unknown_destination() -> None:
    r = Request(1, 0, 9999, (0.5,), DeliveryWindow(0.0, 10.0))
    with pytest.raises(RequestError, match="9999"):
        validate_request(NET, PAPER_PROFILE, r)


def test_window_must_be_ordered() -> None:
    with pytest.raises(ValueError):
        DeliveryWindow(10.0, 5.0)
