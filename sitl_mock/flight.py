"""Flight of the mock vehicle: physics steps, guidance, landing, charging stops and failures.

Plain functions over the :class:`~sitl_mock.vehicle.Vehicle` state: :func:`physics` advances one
fixed step (ground: pad charging and auto-disarm; air: guidance, point mass, attitude, battery);
:func:`enter`, :func:`takeoff`, :func:`fly_to` and :func:`start_landing` are the primitives the
command and mission handlers steer with.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

from sitl_mock import missions
from sitl_mock.common import M, Phase
from sitl_mock.modes import Autopilot, Behaviour, custom_mode
from sitl_mock.scenario import SoftFailureSpec

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

log = logging.getLogger("sitl_mock.vehicle")


def physics(v: Vehicle, dt: float) -> None:
    """Advance the vehicle by one physics step of ``dt`` seconds."""
    t = v._t
    spec_soft = v.spec.soft_failure
    if spec_soft is not None and v.soft is None and t >= spec_soft.at_s - 1e-9:
        begin_soft_failure(v, spec_soft, "scenario")
    if v.phase in (Phase.LANDED, Phase.STOPPED):
        ground(v, dt)
    else:
        fly(v, dt)
    if v.truth is not None:
        v.truth.battery(v.sysid, t, v.battery.remaining_pct)


def ground(v: Vehicle, dt: float) -> None:
    v.pm.stop()
    if v.phase is Phase.STOPPED:
        v.battery.idle()
        return
    if v.armed and v.landed_at_s is not None:
        delay = v.params.disarm_delay_s()
        if delay > 0 and v._t - v.landed_at_s >= delay:
            v.armed = False
    if v.armed and v.armed_at_s is not None and v.strict:
        # ArduCopter disarms DISARM_DELAY s after arming without a takeoff, PX4 after
        # COM_DISARM_PRFLT (ArduCopter motors.cpp auto_disarm_check; PX4 Commander)
        delay = v.params.preflight_disarm_s()
        if delay > 0 and v._t - v.armed_at_s >= delay:
            v.armed = False
            v.armed_at_s = None
    if v.world.has_pad(v.sysid):
        if not v._pad_logged:
            v._pad_logged = True
            truth_charging(v, "pad")
        if v.battery.soc < 1.0:
            v.battery.charge(v.profile.charger_power_w, dt)
        else:
            v.battery.idle()
            if not v._full_logged:
                v._full_logged = True
                truth_charging(v, "full")
    else:
        v.battery.idle()
    if v.battery.empty and v.phase is Phase.LANDED and not v.world.has_pad(v.sysid):
        hard_failure(v, "battery empty")


def fly(v: Vehicle, dt: float) -> None:
    pm = v.pm
    if v.phase is not Phase.FALLING:
        guide(v)
    pm.step(dt)
    update_attitude(v, dt)
    update_signature(v)
    v.battery.drain(v._flight_power_w() if v.phase is not Phase.FALLING else 0.0, dt)
    if v.battery.empty and v.phase is not Phase.FALLING:
        hard_failure(v, "battery empty")
    if v.phase is Phase.TAKEOFF and abs(pm.up_m - pm.target_up_m) < 0.3:
        v.phase = Phase.AIRBORNE
        if v.autopilot is Autopilot.PX4 and v.behaviour is Behaviour.TAKEOFF:
            set_behaviour(v, Behaviour.HOLD)
    if v.phase in (Phase.LANDING, Phase.FALLING) and pm.up_m <= 0.0 and pm.vu_m_s >= 0.0:
        touchdown(v)


def guide(v: Vehicle) -> None:
    """Per-step targets of the current behaviour."""
    pm = v.pm
    if v.behaviour is Behaviour.MISSION and v.mission.running:
        missions.run_mission(v)
    if v.behaviour is Behaviour.RTL and v.phase is not Phase.LANDING:
        rtl_alt = max(v.params.rtl_alt_m(), 0.0)
        if v.rtl_stage == 0:
            pm.set_target(pm.north_m, pm.east_m, max(pm.up_m, rtl_alt))
            if pm.up_m >= rtl_alt - 0.5:
                v.rtl_stage = 1
        if v.rtl_stage == 1:
            pm.set_target(0.0, 0.0, max(pm.target_up_m, rtl_alt))
            if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                start_landing(v, None)
    if v.phase is Phase.LANDING:
        if v.land_target is not None:
            n, e = v.land_target
            pm.set_target(n, e, pm.up_m)
            if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                v.land_target = None
        else:
            pm.hold_vertical = True
            pm.target_up_m = -1.0


def start_landing(v: Vehicle, target: tuple[float, float] | None) -> None:
    v.phase = Phase.LANDING
    v.land_target = target
    v.pm.hold_vertical = False
    if target is None:
        v.pm.set_target(v.pm.north_m, v.pm.east_m, -1.0)
        v.pm.hold_vertical = True


def touchdown(v: Vehicle) -> None:
    pm = v.pm
    pm.up_m = 0.0
    pm.stop()
    pm.hold_vertical = False
    pm.hold_here()
    v.landed_at_s = v._t
    if v.phase is Phase.FALLING:
        v.phase = Phase.STOPPED
        v.armed = False
        v.battery.idle()
        return
    v.phase = Phase.LANDED
    if v.behaviour is Behaviour.MISSION and v.mission.running:
        missions.mission_reached(v, v.mission.current)
        v.mission.running = False
    lat, lon = v._latlon()
    near = v.world.nearest_node(lat, lon)
    if near is not None and v.world.node_of(v.sysid) is None:
        got = v.world.arrive(near[0], v.sysid)
        v._pad_logged = False
        v._full_logged = False
        truth_charging(v, "arrive", node=near[0], pad=got)
        if got:
            v._pad_logged = True
            truth_charging(v, "pad")


_CHARGING_TEXT: dict[str, str] = {
    "arrive": "Landed at node {node}: waiting for a pad",
    "pad": "Charging on a pad at node {node}",
    "full": "Battery full at node {node}",
    "leave": "Left node {node}",
}


def truth_charging(v: Vehicle, event: str, **extra: Any) -> None:
    """A charging-stop event: STATUSTEXT to the link, and a ground-truth record."""
    node = extra.pop("node", v.world.node_of(v.sysid))
    if not (event == "arrive" and extra.get("pad")):
        text = _CHARGING_TEXT[event].format(node=node)
        v._status_text(M.MAV_SEVERITY_INFO, text)
    if v.truth is None:
        return
    v.truth.charging(
        v.sysid,
        {
            "event": event,
            "node": node,
            "time_s": round(v._t, 3),
            "battery_pct": round(v.battery.remaining_pct, 3),
            **extra,
        },
    )


def begin_soft_failure(v: Vehicle, spec: SoftFailureSpec, source: str) -> None:
    v.soft = spec
    v.soft_source = source
    v.multiplier = spec.multiplier
    if v.truth is not None:
        v.truth.soft_failure(v.sysid, v._t, spec.multiplier, source)
    log.debug("vehicle %d: soft failure (x%.2f, %s)", v.sysid, spec.multiplier, source)


def hard_failure(v: Vehicle, cause: str) -> None:
    if v.hard_failed:
        return
    if v.truth is not None:
        v.truth.hard_failure(v.sysid, v._t, cause)
    log.debug("vehicle %d: hard failure (%s)", v.sysid, cause)
    v._status_text(M.MAV_SEVERITY_EMERGENCY, f"Hard failure: {cause}")
    if v.in_air:
        v.phase = Phase.FALLING
        v.pm.vertical_rate_m_s = v.pm.limits.descent_rate_m_s
        v.pm.hold_vertical = True
        v.pm.set_target(v.pm.north_m, v.pm.east_m, -1.0)
    else:
        v.phase = Phase.STOPPED
        v.armed = False
    v.mission.running = False


def update_attitude(v: Vehicle, dt: float) -> None:
    pm = v.pm
    if pm.ground_speed_m_s > 0.5:
        v._yaw_rad = pm.course_rad()
    mass = v.profile.body_mass_kg + v.profile.battery_mass_kg + v.payload_kg
    cd_area = (
        v.profile.cd_area_body_m2
        + v.profile.cd_area_battery_m2
        + v.profile.cd_area_payload_m2_per_kg * v.payload_kg
    )
    air = pm.airspeed_m_s
    drag_acc = 0.5 * v.profile.air_density_kg_m3 * air * air * cd_area / mass
    roll, pitch = pm.attitude_rad(drag_acc, v._yaw_rad)
    if v.soft is not None:
        # ALFA-like wobble after a fault: a few degrees at about 1 Hz.
        k = min(v.soft.imu_noise_scale, 10.0) * 0.01
        roll += k * math.sin(2.0 * math.pi * 1.1 * v._t)
        pitch += k * math.cos(2.0 * math.pi * 0.9 * v._t)
    old = v._att
    new = (roll, pitch, v._yaw_rad)
    rates = []
    for a, b in zip(old, new, strict=True):
        d = (b - a + math.pi) % (2.0 * math.pi) - math.pi
        rates.append(d / dt)
    v._att = new
    v._att_rate = (rates[0], rates[1], rates[2])


def update_signature(v: Vehicle) -> None:
    """Cross-track oscillation after a soft failure (applied to all position telemetry)."""
    if v.soft is None or v.soft.xtrack_error_m <= 0.0 or v.pm.ground_speed_m_s < 0.5:
        v._xtrack_offset = (0.0, 0.0)
        return
    amp = v.soft.xtrack_error_m * math.sin(2.0 * math.pi * v._t / 8.0)
    c = v.pm.course_rad()
    v._xtrack_offset = (-math.sin(c) * amp, math.cos(c) * amp)


def set_behaviour(v: Vehicle, behaviour: Behaviour) -> None:
    """Switch to the flight mode of ``behaviour`` (nothing else changes)."""
    v.custom_mode = custom_mode(v.autopilot, behaviour)
    v.behaviour = behaviour


def enter(v: Vehicle, behaviour: Behaviour) -> None:
    """Start doing what a newly selected mode does."""
    v.behaviour = behaviour
    if not v.in_air:
        if behaviour is Behaviour.MISSION and v.armed and v.mission.items:
            missions.start_mission(v)
        return
    if behaviour is Behaviour.LAND:
        start_landing(v, None)
    elif behaviour is Behaviour.RTL:
        v.rtl_stage = 0
        if v.phase is Phase.LANDING:
            v.phase = Phase.AIRBORNE
    elif behaviour is Behaviour.MISSION:
        if v.phase is Phase.LANDING:
            v.phase = Phase.AIRBORNE
        if v.mission.items:
            missions.start_mission(v)
    else:
        if v.phase is Phase.LANDING:
            v.phase = Phase.AIRBORNE
            v.pm.hold_vertical = False
        v.pm.hold_here()


def takeoff(v: Vehicle, rel_alt_m: float) -> None:
    """Leave the node (releasing its pad) and climb to ``rel_alt_m``."""
    v.armed_at_s = None
    if v.world.node_of(v.sysid) is not None:
        node = v.world.node_of(v.sysid)
        v.world.leave(v.sysid)
        truth_charging(v, "leave", node=node)
    v.phase = Phase.TAKEOFF
    v.pm.hold_vertical = False
    v.pm.vertical_rate_m_s = None
    v.pm.set_target(v.pm.north_m, v.pm.east_m, rel_alt_m)
    v._track_start = (v.pm.north_m, v.pm.east_m)


def fly_to(v: Vehicle, n: float, e: float, rel: float) -> None:
    """Fly straight to local ``n``, ``e`` (m from home) at relative altitude ``rel``."""
    if v.phase in (Phase.LANDING, Phase.TAKEOFF):
        v.phase = Phase.AIRBORNE
    v.pm.hold_vertical = False
    v.land_target = None
    v._track_start = (v.pm.north_m, v.pm.east_m)
    v.pm.set_target(n, e, rel)


def speed_ok(v: Vehicle, speed_m_s: float) -> bool:
    """``speed_m_s`` is a horizontal speed the vehicle accepts (it flies at most its top speed).

    Both stacks accept a DO_CHANGE_SPEED above what they fly and cap it (ArduCopter at the
    airframe's lean-limited top speed, PX4 at MPC_XY_VEL_MAX: ``ParamTable.top_speed_m_s``);
    the mock refuses only what no multicopter flies, above :data:`COMMAND_SPEED_MAX_M_S`."""
    return 0.0 < speed_m_s <= COMMAND_SPEED_MAX_M_S


COMMAND_SPEED_MAX_M_S = 100.0
"""The mock's sanity bound on a commanded speed (DENIED above; neither stack has one)."""
