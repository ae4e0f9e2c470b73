"""Per-drone results: figures, the failure reason, the table, the verdict and the JSON."""

from __future__ import annotations

import json
from typing import Any

import pytest

from tools.sitl.summary import (
    command_failures,
    distance_m,
    drone_result,
    format_table,
    planned_leg_s,
    sitl_crash,
    summary_dict,
    verdict,
)
from tools.sitl.watch import Flight, Truth

PAD = (40.760989, -73.973309)
TAKEOFF_NAN_LOG = [
    "2026-12-15 05:49:58.732Z INFO companion: drone 1: MAV_CMD_NAV_TAKEOFF (22) failed: "
    "no COMMAND_ACK within 0.5 s after 4 attempts"
] * 12 + ["drone 1: MAV_CMD_SET_MESSAGE_INTERVAL (511) failed: FAILED by the vehicle"]
FPE = ["Waiting for connection ....", "ERROR: Floating point exception - aborting"]


def _truth(
    flights: tuple[Flight, ...] = (),
    *,
    heartbeats: int = 50,
    mode: int = 0,
    armed: bool = False,
    texts: tuple[tuple[float | None, int, str], ...] = (),
    rel_alt_m: float = 0.0,
) -> Truth:
    return Truth(
        connected=True, heartbeats=heartbeats, autopilot=3, mode=mode, armed=armed,
        first_boot_s=2.7, last_boot_s=300.0, lat_deg=40.746922, lon_deg=-73.97122,
        rel_alt_m=rel_alt_m, landed_state=1, flights=flights, max_rel_alt_m=30.0,
        max_ground_speed_m_s=15.05, reboots=0, texts=texts, bad_bytes=120, undecodable=0,
    )  # fmt: skip


def _report(arrival_s: float = 93.96, wait_s: float = 6.0) -> dict[str, Any]:
    return {"plan": {"legs": [{"expected_arrival_s": arrival_s, "wait_before_s": wait_s}]}}


def test_a_drone_that_landed_on_the_pad_passes_with_its_figures() -> None:
    landed = (PAD[0] + 2e-6, PAD[1])  # 0.22 m north of the pad
    f = Flight(45.0, 9.0, 247.0, 49.4, *landed)
    r = drone_result(1, 0, _truth((f,)), _report(), PAD, "node 18", 5.0)
    assert r.ok and r.departed and r.landed
    assert r.powerup_to_departure_s == 45.0 and r.powerup_to_departure_wall_s == 9.0
    assert r.flown_leg_s == 202.0
    assert r.planned_leg_s == pytest.approx(87.96)
    assert r.landing_error_m == pytest.approx(0.22, abs=0.01)
    assert r.reason == "landed 0.2 m from node 18's pad"


def test_landing_more_than_5_m_away_fails_and_says_how_far() -> None:
    f = Flight(45.0, 9.0, 247.0, 49.4, PAD[0] + 1e-4, PAD[1])  # 11.1 m
    r = drone_result(2, 1, _truth((f,)), None, PAD, "node 18", 5.0)
    assert not r.ok and r.landed
    assert r.reason == "landed 11.1 m from node 18's pad (more than 5 m)"


def test_never_departed_names_the_sitl_crash_and_the_failed_command() -> None:
    r = drone_result(1, 0, _truth(armed=True), _report(), PAD, "node 18", 5.0,
                     TAKEOFF_NAN_LOG, FPE)  # fmt: skip
    assert not r.ok and not r.departed
    assert r.reason == (
        "drone 1 never departed: SITL aborted (ERROR: Floating point exception - aborting); "
        "NAV_TAKEOFF NO ACK x12; vehicle armed in STABILIZE"
    )


def test_never_departed_quotes_the_autopilots_last_prearm_reason() -> None:
    texts = ((3.0, 2, "PreArm: EKF attitude is bad"), (9.0, 2, "PreArm: Need 3D Fix"),
             (12.0, 2, "PreArm: Need 3D Fix"))  # fmt: skip
    log = ["drone 3: MAV_CMD_COMPONENT_ARM_DISARM (400) failed: FAILED by the vehicle"] * 3
    r = drone_result(3, 2, _truth(texts=texts, mode=4), None, PAD, "node 18", 5.0, log)
    assert r.prearm == ("PreArm: EKF attitude is bad", "PreArm: Need 3D Fix")
    assert r.reason == (
        "drone 3 never departed: COMPONENT_ARM_DISARM FAILED x3; "
        "last PreArm: 'PreArm: Need 3D Fix'; vehicle disarmed in GUIDED"
    )


def test_a_vehicle_never_heard_says_so() -> None:
    r = drone_result(1, 0, _truth(heartbeats=0), None, PAD, "node 18", 5.0,
                     notes=["companion exited 2: error: bad config"])  # fmt: skip
    assert r.reason == (
        "drone 1 never departed: companion exited 2: error: bad config; "
        "the watcher never heard the vehicle"
    )


def test_departed_but_not_landed_says_where_it_was() -> None:
    f = Flight(45.0, 9.0)
    r = drone_result(1, 0, _truth((f,), mode=4, armed=True, rel_alt_m=29.8), None, PAD,
                     "node 18", 5.0)  # fmt: skip
    assert not r.landed and r.flown_leg_s is None
    assert r.reason.startswith("drone 1 departed but never landed (last seen 29.8 m up): ")


def test_the_leg_is_timed_from_the_first_departure_to_the_last_landing() -> None:
    hop = Flight(45.0, 9.0, 60.0, 12.0, 40.7469, -73.9712)
    leg = Flight(70.0, 14.0, 250.0, 50.0, *PAD)
    r = drone_result(1, 0, _truth((hop, leg)), None, PAD, "node 18", 5.0)
    assert r.flown_leg_s == 205.0 and r.ok


def test_command_failures_are_counted_per_command_and_result() -> None:
    lines = (
        ["x: MAV_CMD_NAV_TAKEOFF (22) failed: FAILED by the vehicle after 1 attempt"] * 3
        + ["x: MAV_CMD_DO_REPOSITION (192) failed: UNSUPPORTED by the vehicle"]
        + ["x: MAV_CMD_COMPONENT_ARM_DISARM (400) failed: DENIED by the vehicle"] * 2
        + ["x: MAV_CMD_REQUEST_MESSAGE (512) failed: FAILED"] * 9
        + ["unrelated line"]
    )
    assert command_failures(lines) == [
        "NAV_TAKEOFF FAILED x3",
        "COMPONENT_ARM_DISARM DENIED x2",
        "DO_REPOSITION UNSUPPORTED x1",
    ]
    assert command_failures(lines, top=1) == ["NAV_TAKEOFF FAILED x3"]


def test_sitl_crash_lines() -> None:
    assert sitl_crash(["bind port 5760 for 0", "bind failed on port 5760 - Address in use"])
    assert sitl_crash(["Serial port 0 on TCP port 5760", "Closed connection on port 0"]) is None


@pytest.mark.parametrize(
    "report", [None, {}, {"plan": {"legs": []}}, {"plan": {"legs": [{"x": 1}]}}]
)
def test_planned_time_is_none_without_a_plan(report: dict[str, Any] | None) -> None:
    assert planned_leg_s(report) is None


def test_verdict_needs_every_drone_and_at_least_one() -> None:
    good = drone_result(1, 0, _truth((Flight(1.0, 1.0, 9.0, 2.0, *PAD),)), None, PAD, "n", 5.0)
    bad = drone_result(2, 1, _truth(), None, PAD, "n", 5.0)
    assert verdict([good]) and not verdict([good, bad]) and not verdict([])


def test_table_and_json_carry_every_drone() -> None:
    good = drone_result(1, 0, _truth((Flight(40.0, 8.0, 240.0, 48.0, *PAD),)), _report(), PAD,
                        "node 18", 5.0)  # fmt: skip
    bad = drone_result(2, 1, _truth(), None, PAD, "node 18", 5.0, TAKEOFF_NAN_LOG, FPE)
    table = format_table([good, bad]).splitlines()
    assert len(table) == 4 and table[1].split()[:4] == ["1", "0", "40.0", "8.0"]
    assert table[1].endswith("yes") and table[2].endswith("NO")
    assert table[3] == bad.reason
    data = json.loads(json.dumps(summary_dict([good, bad], {"n_drones": 2})))
    assert data["n_drones"] == 2
    assert data["ok"] is False and [d["drone_id"] for d in data["drones"]] == [1, 2]
    assert data["drones"][0]["landing_error_m"] == 0.0


def test_distance_is_the_great_circle() -> None:
    assert distance_m(40.746922, -73.97122, *PAD) == pytest.approx(1574.0, abs=0.1)


def test_meta_cannot_hide_the_verdict() -> None:
    with pytest.raises(ValueError, match="must not carry"):
        summary_dict([], {"ok": True})
