"""The mock vehicle flies a leg exactly as the composers plan it (time and battery, pad to pad)."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from companion.core.compose.base import leg_travel_s, phases_consumption_pct, phases_for
from companion.core.energy import PAPER_PROFILE
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.skyway import SkywayNetwork, SkywayNode, offset_deg
from sitl_mock.scenario import DroneSpec
from sitl_mock.vehicle import Phase
from sitl_mock.world import World
from tests.sitl_mock.helpers import HOME, Gcs, M, make_vehicle

LEG_M = 2000.0


def _network() -> SkywayNetwork:
    lat1, lon1 = offset_deg(HOME[0], HOME[1], 1600.0, 1200.0)  # 2000 m away
    return SkywayNetwork(
        nodes=(SkywayNode(0, HOME[0], HOME[1], 1), SkywayNode(1, lat1, lon1, 1)),
        segments=((0, 1, LEG_M),),
    )


def _run_until(gcs: Gcs, done: Callable[[], bool], limit_s: float) -> None:
    end = gcs.t + limit_s
    while not done() and gcs.t < end:
        gcs.run(0.05)
    assert done(), "the vehicle did not get there in time"


@pytest.mark.parametrize("speed_kmh", [105.0, 70.0])
def test_a_leg_pad_to_pad_matches_the_planned_time_and_energy(speed_kmh: float) -> None:
    payload = 0.5
    world = World(_network())
    v, _ = make_vehicle(world=world, spec=DroneSpec(sysid=1, payload_kg=payload))
    gcs = Gcs(v)
    gcs.run(1.0)
    fp = DEFAULT_PHASES
    speed = speed_kmh / 3.6
    start_j = v.battery.consumed_j
    # as the companion's pilot flies a leg: arm, take off, speed + reposition, land
    gcs.guided()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    t_takeoff = gcs.t
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, fp.cruise_alt_m) == 0
    _run_until(gcs, lambda: v.phase is Phase.AIRBORNE and abs(v.pm.vu_m_s) < 0.05, 30.0)
    n1 = world.network.node(1)
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, speed, -1) == M.MAV_RESULT_ACCEPTED
    got = gcs.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, speed, 1, 0, math.nan,
        round(n1.lat_deg * 1e7), round(n1.lon_deg * 1e7), fp.cruise_alt_m,
    )  # fmt: skip
    assert got == M.MAV_RESULT_ACCEPTED
    _run_until(gcs, lambda: v.pm.horizontal_distance_m < 0.5 and v.pm.ground_speed_m_s < 0.1, 300)
    gcs.run(fp.settle_s)
    assert gcs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    _run_until(gcs, lambda: v.phase is Phase.LANDED, 60.0)
    assert v.landed_at_s is not None
    flown_s = v.landed_at_s - t_takeoff
    used_pct = 100.0 * (v.battery.consumed_j - start_j) / PAPER_PROFILE.battery_capacity_j

    phases = phases_for(LEG_M, speed)
    planned_s = leg_travel_s(phases) - fp.arm_s  # the mock arms at once
    planned_pct = phases_consumption_pct(PAPER_PROFILE, payload, phases, 0.0, None, fp)
    assert flown_s == pytest.approx(planned_s, abs=0.5)  # measured: within 0.05 s
    assert used_pct == pytest.approx(planned_pct, rel=0.003)  # measured: within 0.04 %
    # without the phases the plan would be far off (what the composers used to assume)
    cruise_only = phases_consumption_pct(PAPER_PROFILE, payload, phases, 0.0, None)
    assert used_pct > cruise_only * 1.05
