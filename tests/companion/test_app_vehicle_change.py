"""The core on a vehicle change mid-leg: a vehicle found disarmed on the ground while the pilot
cruises is re-planned (readiness again, the leg resumed from where the vehicle is)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from companion.app.pilot import Stage
from companion.app.protocol import PlannedLeg
from companion.mavlink.dialect import mavlink2 as M
from companion.mavlink.names import Event
from tests.companion import mavmsgs as mm
from tests.companion.core_rig import Rig


def _at(r: Rig, node: int, ms: int, rel_alt_m: float) -> Any:
    n = r.core.net.node(node)
    return mm.wire(
        M.MAVLink_global_position_int_message(
            ms, round(n.lat_deg * 1e7), round(n.lon_deg * 1e7), 0, round(rel_alt_m * 1000),
            0, 0, 0, 0,
        )
    )  # fmt: skip


def _armed(armed: bool) -> Any:
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return mm.wire(
        M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 4, M.MAV_STATE_ACTIVE, 3
        )
    )


def test_disarmed_on_the_ground_while_cruising_is_re_planned(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    c = r.core
    r.feed(*r.good(), _at(r, 0, 10_000, 0.0))
    r.tick()
    leg = PlannedLeg(0, (0, 2), ((100.0, 20.0),), 0.0, "maintain", "", 250.0)
    c.plan = replace(c.plan, legs=(leg,), t0_vehicle_s=10.0)
    r.feed(_armed(True), mm.landed(M.MAV_LANDED_STATE_IN_AIR), _at(r, 0, 20_000, 30.0))
    c.pilot.start_leg(leg, 20.0, c.view)  # mid-air: cruising
    assert c.pilot.stage is Stage.CRUISE
    r.ground()
    old = c.pilot
    r.feed(_armed(False), mm.landed(M.MAV_LANDED_STATE_ON_GROUND), _at(r, 0, 30_000, 0.0))
    r.tick()
    r.feed(_at(r, 0, 31_500, 0.0))
    r.tick()
    changes = c.report()["readiness"]["vehicle_changes"]
    assert [x["kind"] for x in changes] == ["disarmed in flight"], r.lines
    assert "while the pilot was in cruise" in changes[0]["detail"]
    assert Event.VEHICLE_REBOOTED in r.ground()[0]
    # the vehicle is ready and stands at node 0: the companion holds the leg for the leader to
    # re-compose from there (its status says where it is and that its vehicle changed) ...
    assert c.pilot is not old and c.pilot.leg is None
    assert any("waiting for the leader to re-compose" in ln for ln in r.lines), r.lines
    st = c.statuses[c.drone_id]
    assert st.at_node == 0 and st.changes == 1
    # ... and flies it again at once when the leader says so (the swarm is split)
    c.plan = replace(c.plan, extra={"refly": [c.drone_id]})
    r.feed(_at(r, 0, 33_000, 0.0))
    r.tick()
    assert c.pilot.leg is not None and c.pilot.leg.index == 0
    assert c.pilot.stage.value == Stage.ARM.value
    assert any("flying leg 1 again" in ln for ln in r.lines)


def test_disarmed_away_from_any_node_resumes_the_leg_at_once(tmp_path: Path) -> None:
    r = Rig(tmp_path)
    c = r.core
    r.feed(*r.good(), _at(r, 0, 10_000, 0.0))
    r.tick()
    leg = PlannedLeg(0, (0, 2), ((100.0, 20.0),), 0.0, "maintain", "", 250.0)
    c.plan = replace(c.plan, legs=(leg,), t0_vehicle_s=10.0)
    r.feed(_armed(True), mm.landed(M.MAV_LANDED_STATE_IN_AIR), _at(r, 0, 20_000, 30.0))
    c.pilot.start_leg(leg, 20.0, c.view)
    a, b = c.net.node(0), c.net.node(2)
    mid = M.MAVLink_global_position_int_message(
        30_000, round((a.lat_deg + b.lat_deg) * 5e6), round((a.lon_deg + b.lon_deg) * 5e6),
        0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    r.feed(_armed(False), mm.landed(M.MAV_LANDED_STATE_ON_GROUND), mm.wire(mid))
    r.tick()
    mid2 = M.MAVLink_global_position_int_message(31_500, mid.lat, mid.lon, 0, 0, 0, 0, 0, 0)
    r.feed(mm.wire(mid2))
    r.tick()
    assert c.pilot.leg == leg and c.pilot.stage.value == Stage.ARM.value, r.lines
    assert any("resuming leg 1 after the change" in ln for ln in r.lines)
