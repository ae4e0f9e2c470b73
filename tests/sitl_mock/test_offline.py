"""Earlier flights flown offline by the companion's pilot and endpoint against the mock vehicle
(:mod:`sitl_mock.offline`), in vehicle time."""

from __future__ import annotations

import dataclasses
import itertools
import math
import statistics

from companion.core.skyway import default_network, haversine_m
from sitl_mock.offline import DEFAULT_FLIGHT_S, fly, plan_flights, turn_points


def test_turn_points_cover_the_whole_flight_and_turn_at_most_the_limit() -> None:
    f = plan_flights(4, 0.5, 1, 11, DEFAULT_FLIGHT_S)[0]
    net = turn_points(f, default_network().node(0))
    nodes = net.nodes
    assert nodes[0].node_id == 0 and len(nodes) >= 3
    total_m = sum(
        haversine_m(a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg)
        for a, b in itertools.pairwise(nodes)
    )
    assert total_m > f.speed_m_s * f.duration_s  # the flight never runs out of path
    for a, b in itertools.pairwise(nodes):
        assert math.isclose(
            haversine_m(a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg), f.leg_m, rel_tol=0.01
        )
    assert turn_points(f, default_network().node(0)) == net  # deterministic


def test_the_pilot_flies_the_planned_speed_and_every_command_is_accepted() -> None:
    plan = plan_flights(5, 0.4, 2, 11, 90.0)[1]
    f = dataclasses.replace(plan, duration_s=90.0, onset_s=None)
    rec = fly(f)
    assert rec.commands_failed == 0
    assert 88 <= len(rec.vectors) <= 92  # one vector per second of the feature clock
    cruise = [speed for t, _, _, speed in rec.energy if t - f.clock_offset_s > 40.0]
    assert abs(statistics.median(cruise) - f.speed_m_s) < 1.0  # DO_CHANGE_SPEED was obeyed
    assert rec.onset_feature_s is None
    assert rec.energy[-1][1] < rec.energy[0][1]  # the battery drained in flight


def test_a_soft_failure_is_labelled_on_the_feature_clock_and_raises_the_power() -> None:
    f = next(x for x in plan_flights(6, 0.5, 10, 11, 120.0) if x.onset_s is not None)
    f = dataclasses.replace(f, onset_s=60.0, multiplier=1.8)
    rec = fly(f)
    assert rec.onset_feature_s == 60.0 + f.clock_offset_s
    on = rec.onset_feature_s
    before = [p for t, _, p, _ in rec.energy if on - 20.0 < t < on - 2.0]
    after = [p for t, _, p, _ in rec.energy if on + 5.0 < t < on + 20.0]
    assert statistics.median(after) > 1.4 * statistics.median(before)
