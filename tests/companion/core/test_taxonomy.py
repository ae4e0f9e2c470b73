"""The failure taxonomy as functions."""

from __future__ import annotations

import pytest

from companion.core.taxonomy import (
    DroneFailure,
    SwarmFailure,
    classify_drone,
    classify_swarm,
    delivery_outcome,
)


@pytest.mark.parametrize(
    ("p", "delta", "expected"),
    [
        (1.0, 0.0, DroneFailure.NONE),
        (1.0, 0.3, DroneFailure.SOFT),
        (1.0, 0.8, DroneFailure.HARD),
        (1.0, 0.2, DroneFailure.SOFT),
        (1.0, 0.7, DroneFailure.SOFT),
    ],
)
def test_drone_level(p: float, delta: float, expected: DroneFailure) -> None:
    # hard: p - δ <= σ ; soft: σ < p - δ <= α
    assert classify_drone(p, delta, sigma=0.25, alpha=0.8) is expected


def test_drone_level_rejects_bad_thresholds() -> None:
    with pytest.raises(ValueError):
        classify_drone(1.0, 0.1, sigma=0.9, alpha=0.5)
    with pytest.raises(ValueError):
        classify_drone(1.0, -0.1, sigma=0.1, alpha=0.5)


def test_swarm_level() -> None:
    n, s, h = DroneFailure.NONE, DroneFailure.SOFT, DroneFailure.HARD
    assert classify_swarm([n, n], omega=2) is SwarmFailure.NONE
    assert classify_swarm([s, n, n], omega=2) is SwarmFailure.PARTIAL
    assert classify_swarm([s, s, n], omega=2) is SwarmFailure.COMPLETE
    assert classify_swarm([h, n, n], omega=3) is SwarmFailure.COMPLETE


def test_delivery_mission() -> None:
    ok = delivery_outcome([100.0, 110.0], 50.0, 200.0, rho_s=30.0)
    assert ok.success and ok.reasons == ()
    early = delivery_outcome([40.0, 45.0], 50.0, 200.0, rho_s=30.0)
    assert early.early and not early.success
    late = delivery_outcome([190.0, 210.0], 50.0, 200.0, rho_s=30.0)
    assert late.reasons == ("late",)
    apart = delivery_outcome([60.0, 150.0], 50.0, 200.0, rho_s=30.0)
    assert apart.reasons == ("non_simultaneous",)
