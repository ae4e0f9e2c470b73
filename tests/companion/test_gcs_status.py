"""What the companion tells the ground station: mission progress keys and EVENT codes."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.app.core import CompanionCore
from companion.app.protocol import Plan, PlannedLeg
from companion.config import loads_config
from companion.core.forecast import FailureForecast
from companion.core.skyway import haversine_m
from companion.mavlink.dialect import decode_frame
from companion.mavlink.names import Event
from groundlink.tlog import StreamParser
from tests.companion._app_harness import swarm_toml


class _Capture:
    def __init__(self, core: CompanionCore) -> None:
        self.core = core
        core.gcs_enabled = True

    @property
    def sent(self) -> list[bytes]:
        return self.core.gcs_out

    def take(self) -> tuple[dict[str, float], list[int]]:
        """(NAMED_VALUE_FLOAT values, EVENT codes) sent since the last take."""
        values: dict[str, float] = {}
        events: list[int] = []
        for f in StreamParser().feed(b"".join(self.sent), 0):
            assert (f.sysid, f.compid) == (1, 191)
            msg = decode_frame(f.raw)
            if msg.get_type() == "NAMED_VALUE_FLOAT":
                values[msg.name] = msg.value
            elif msg.get_type() == "NAMED_VALUE_INT":
                assert msg.name == "EVENT"
                events.append(msg.value)
        self.sent.clear()
        return values, events


def _companion(tmp_path: Path) -> tuple[CompanionCore, _Capture]:
    toml = swarm_toml(3, (0.3, 0.4, 0.5), 63, (200.0, 400.0), history_dir=tmp_path,
                      predictor="model")  # fmt: skip
    c = CompanionCore(loads_config(toml), 1, say=lambda s: None)
    cap = _Capture(c)
    return c, cap


def test_mission_progress_on_the_mission_clock(tmp_path: Path) -> None:
    c, cap = _companion(tmp_path)
    c.view.vehicle_s = 1000.0
    c._gcs_status()
    values, events = cap.take()
    assert (values["LEG"], values["LEGS"], values["WIN_ST"], values["WIN_ET"]) == (0, 0, 200, 400)
    assert "MISSION_S" not in values and events == []
    leg = PlannedLeg(0, (0, 63), ((100.0, 20.0),), 0.0, "maintain", "", 250.0)
    c.plan = Plan(1, (leg,), 0, 0.0, (100.0,) * 3, (0,), (), t0_vehicle_s=900.0)
    node0 = c.net.node(0)
    c.view.lat_deg, c.view.lon_deg = node0.lat_deg, node0.lon_deg
    c._gcs_status()
    values, _ = cap.take()
    assert values["MISSION_S"] == pytest.approx(100.0)
    assert (values["LEG"], values["LEGS"], values["NEXT_NODE"]) == (1, 1, 63)
    n63 = c.net.node(63)
    dist = haversine_m(node0.lat_deg, node0.lon_deg, n63.lat_deg, n63.lon_deg)
    assert values["NODE_DIST"] == pytest.approx(dist, rel=1e-5)
    assert values["LEG_ETA"] == 250.0 and values["ETA_S"] == 250.0  # the leg ends at 63


def test_prediction_and_hard_failure_events_are_sent_on_change(tmp_path: Path) -> None:
    c, cap = _companion(tmp_path)
    c.view.vehicle_s = 10.0
    acted: list[tuple[FailureForecast, float] | None] = [None]
    c.acted_forecast = lambda: acted[0]  # type: ignore[method-assign]
    c._gcs_status()
    assert cap.take()[1] == []
    acted[0] = (FailureForecast(c.drone_id, 30.0, 1.5, 10.0), 120.0)
    c._gcs_status()
    values, events = cap.take()
    assert events == [Event.SOFT_FAILURE_PREDICTED] and values["TTF"] == 30.0
    c._gcs_status()
    assert cap.take()[1] == []  # once, not every status
    acted[0] = None
    c._gcs_status()
    assert cap.take()[1] == [Event.PREDICTION_WITHDRAWN]
    c.view.emergency = True
    c._gcs_status()
    c._gcs_status()
    assert cap.take()[1] == [Event.HARD_FAILURE]


def test_ground_values_come_from_the_legs_forecast(tmp_path: Path) -> None:
    from companion.core.severity import consumption_pct_per_s, drone_severity

    c, cap = _companion(tmp_path)
    fc = ((30.0, 1.8), None, None)  # drone 1: onset 30 s after the leg's composition, x1.8
    leg = PlannedLeg(0, (0, 63), ((100.0, 20.0),), 0.0, "slow_down", "", 250.0, fc)
    c.plan = Plan(1, (leg,), 0, 0.0, (100.0,) * 3, (0,), (), t0_vehicle_s=900.0)
    c.pilot.leg_start_vehicle_s = 900.0
    c.view.vehicle_s = 910.0
    c._gcs_status()
    values, events = cap.take()
    p = c.profile
    rate = consumption_pct_per_s(p, p.base_speed_m_s, 0.3)
    assert values["TTF"] == pytest.approx(20.0)  # aged from the take-off
    assert values["UPTIME"] == pytest.approx((100.0 - rate * 30.0) / (1.8 * rate), rel=1e-6)
    want = drone_severity(1, p, 0.3, p.base_speed_m_s, 2000.0, 100.0, 30.0, 1.8)
    assert want.failure_in_segment and values["DLS"] == pytest.approx(want.dls, rel=1e-6)
    assert values["SLS"] == pytest.approx(want.dls, rel=1e-6)
    assert events == [Event.SOFT_FAILURE_PREDICTED]
