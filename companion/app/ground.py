"""What the ground station is shown besides the forecast: mission progress and severities.

Pure functions of the plan, the vehicle view and the pilot (the core sends them as
NAMED_VALUE_FLOAT from component 191, keys in :mod:`companion.mavlink.names`).
"""

from __future__ import annotations

from companion.app.pilot import Pilot, Stage
from companion.app.protocol import Plan
from companion.app.vehicle import VehicleView
from companion.config import SwarmConfig
from companion.core.energy import DroneProfile
from companion.core.model import Request
from companion.core.severity import drone_severity, sls
from companion.core.skyway import SkywayNetwork, haversine_m
from companion.mavlink import names as gcs_names

__all__ = ["leg_severities", "mission_progress"]


def leg_severities(
    plan: Plan, cfg: SwarmConfig, profile: DroneProfile, drone_id: int
) -> tuple[float, float]:
    """This drone's DLS and the swarm's SLS on the current leg at base speed, from the
    battery and forecasts the leg was composed with (0 if none)."""
    leg = plan.current
    if leg is None or not leg.forecasts or plan.done:
        return 0.0, 0.0
    dist = sum(d * v for d, v in leg.phases)
    vb = profile.base_speed_m_s
    sev = []
    mine = 0.0
    for i, d in enumerate(cfg.drone_ids):
        f = leg.forecasts[i] if i < len(leg.forecasts) else None
        if f is None:
            continue
        payload = cfg.request.packages_kg[i]
        battery = plan.state_battery_pct[i]
        s = drone_severity(d, profile, payload, vb, dist, battery, f[0], f[1])
        if s.failure_in_segment:
            sev.append(s)
            if d == drone_id:
                mine = s.dls
    return mine, sls(sev)


def mission_progress(
    req: Request, plan: Plan, v: VehicleView, pl: Pilot, net: SkywayNetwork
) -> dict[str, float]:
    """Leg k of n, the next node and the distance to it, and the mission clock with the
    planned arrival and the delivery window (all seconds since mission time 0)."""
    out: dict[str, float] = {}
    out[gcs_names.KEY_WINDOW_START_S] = req.window.start_s
    out[gcs_names.KEY_WINDOW_END_S] = req.window.end_s
    if plan.t0_vehicle_s is not None and v.vehicle_s is not None:
        out[gcs_names.KEY_MISSION_S] = v.vehicle_s - plan.t0_vehicle_s
    leg = plan.current
    out[gcs_names.KEY_LEGS] = float(len(plan.legs))
    if leg is None:
        out[gcs_names.KEY_LEG] = 0.0
        return out
    out[gcs_names.KEY_LEG] = float(leg.index + 1)
    flying = pl.leg is not None and pl.leg.index == leg.index and pl.busy
    j = min(pl.waypoint, len(leg.path) - 1) if flying and pl.stage is Stage.CRUISE else -1
    nxt = leg.path[j]
    out[gcs_names.KEY_NEXT_NODE] = float(nxt)
    if v.lat_deg is not None and v.lon_deg is not None:
        n = net.node(nxt)
        out[gcs_names.KEY_NODE_DIST] = haversine_m(v.lat_deg, v.lon_deg, n.lat_deg, n.lon_deg)
    out[gcs_names.KEY_LEG_ETA_S] = leg.expected_arrival_s
    if leg.path[-1] == req.destination_node:
        out[gcs_names.KEY_ETA_S] = leg.expected_arrival_s
    return out
