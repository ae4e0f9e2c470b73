"""Earlier flights flown offline, in vehicle time, by the companion's own pilot (pure).

A drone's *old history* is a set of earlier flights: take-off, a cruise of a few kilometres with
turns at a random speed and, per drone (seeded: non-IID), random soft failures whose wear
precursor grows before the onset (:mod:`sitl_mock.signature`). :func:`fly` flies one of them
against the sans-IO mock :class:`~sitl_mock.vehicle.Vehicle` with the live companion's parts:
the :class:`~companion.link.codec.MavlinkEndpoint` (heartbeats, SET_MESSAGE_INTERVAL, commands
with acknowledgements and retries), the :class:`~companion.app.vehicle.VehicleView` and the
:class:`~companion.app.pilot.Pilot`, which flies the cruise as one leg through turn points
(DO_CHANGE_SPEED + DO_REPOSITION, inner points overflown). The telemetry goes through the same
:class:`~companion.features.window.FeatureWindow` as the live companion. No sockets, no clock
reads: simulated time advances in ``STEP_S`` steps, as fast as the CPU goes.

>>> f = plan_flights(drone_id=2, payload_kg=0.5, n=3, seed=11, duration_s=240.0)[0]
>>> (f.flight_id, f.onset_s is not None)  # every drone has failed at least once
('earlier-01', True)
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from companion.app.autopilot import AutopilotIdentity
from companion.app.pilot import Pilot
from companion.app.protocol import PlannedLeg
from companion.app.vehicle import VehicleView, telemetry_requests
from companion.core.energy import PROFILES
from companion.core.skyway import SkywayNetwork, SkywayNode, default_network, offset_deg
from companion.features.window import FeatureWindow
from companion.link.codec import EndpointConfig, MavlinkEndpoint, MessageReceived
from companion.link.commands import CommandFailed
from companion.link.setpoints import PositionTarget
from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2
from sitl_mock.scenario import DroneSpec, SoftFailureSpec
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World

M = mavlink2
FLIGHT_PREFIX = "earlier-"
PRECURSOR_S = 240.0
"""The fleet's wear precursor (the mock scenario default): the same airframe, the same wear."""
VIBRATION_M_S2 = 0.8
DEFAULT_FLIGHT_S = 240.0
DEFAULT_SEED = 11
TRAIN_SEED = 1001
"""Fleet seed of the shipped mock-domain model (different from the demo's ``DEFAULT_SEED``)."""
STEP_S = 0.1
CRUISE_ALT_M = 30.0
EPOCH_UNIX_S = 1.7e9
TAKEOFF_S = 1.0
"""Vehicle time of the take-off command (the flight's time zero)."""
MAX_TURN_RAD = 1.2

_NOT_READ = (M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_MISSION_CURRENT)
"""Streams neither the feature window nor the vehicle view reads: switched off (faster)."""


@dataclass(frozen=True)
class EarlierFlight:
    """One earlier flight to fly (all times in seconds since take-off)."""

    drone_id: int
    index: int
    seed: int
    payload_kg: float
    duration_s: float
    speed_m_s: float
    heading_rad: float
    leg_m: float
    onset_s: float | None
    multiplier: float
    clock_offset_s: float = 0.0
    """The flight's feature clock starts this long before its take-off (like a live mission's,
    which starts at the first take-off and runs on through the charging stops), so the elapsed
    time the model sees says nothing about the failure."""

    @property
    def flight_id(self) -> str:
        """Flight id in the store."""
        return f"{FLIGHT_PREFIX}{self.index + 1:02d}"


def plan_flights(
    drone_id: int, payload_kg: float, n: int, seed: int, duration_s: float
) -> list[EarlierFlight]:
    """The ``n`` earlier flights of one drone (deterministic in ``seed`` and the drone id).

    Non-IID across drones: each drone has its own failure proneness (0.45-0.95), its own range of
    multipliers and of cruise speeds, drawn from the drone's own generator.
    """
    dr = random.Random(f"tools.history/{seed}/drone/{drone_id}")
    p_fail = dr.uniform(0.45, 0.95)
    k_lo = dr.uniform(1.3, 1.8)
    v_lo = dr.choice((70.0, 80.0, 90.0))
    out = []
    for k in range(n):
        r = random.Random(f"tools.history/{seed}/drone/{drone_id}/flight/{k}")
        fails = r.random() < p_fail if k else True  # every drone has failed at least once
        onset = r.uniform(30.0, duration_s - 15.0) if fails else None
        out.append(
            EarlierFlight(
                drone_id=drone_id,
                index=k,
                seed=r.randrange(1, 2**31),
                payload_kg=payload_kg,
                duration_s=duration_s,
                speed_m_s=r.uniform(v_lo, 120.0) / 3.6,
                heading_rad=r.uniform(0.0, 2.0 * math.pi),
                leg_m=r.uniform(1500.0, 3000.0),
                onset_s=onset,
                multiplier=r.uniform(k_lo, k_lo + 0.6),
                clock_offset_s=r.uniform(0.0, 480.0),
            )
        )
    return out


@dataclass(frozen=True)
class FlownFlight:
    """What one earlier flight produced (times on the flight's feature clock, seconds)."""

    flight: EarlierFlight
    vectors: list[tuple[float, tuple[float, ...]]]
    energy: list[tuple[float, float, float, float]]
    """``(t_s, battery_pct, power_w, speed_m_s)`` per SYS_STATUS after take-off."""
    onset_feature_s: float | None
    commands_failed: int = 0


def turn_points(f: EarlierFlight, home: SkywayNode) -> SkywayNetwork:
    """The flight's cruise as a skyway of turn points: node 0 is home, node ``k`` the ``k``-th
    turn point (``leg_m`` apart, each heading turned by up to ``MAX_TURN_RAD``), enough of them
    for the whole flight at its speed."""
    r = random.Random(f"{f.seed}/turns")
    n = 2 + math.ceil(f.speed_m_s * f.duration_s / f.leg_m)
    nodes = [SkywayNode(0, home.lat_deg, home.lon_deg, pads=1)]
    north = east = 0.0
    heading = f.heading_rad
    for k in range(1, n + 1):
        heading += r.uniform(-MAX_TURN_RAD, MAX_TURN_RAD)
        north += f.leg_m * math.cos(heading)
        east += f.leg_m * math.sin(heading)
        lat, lon = offset_deg(home.lat_deg, home.lon_deg, north, east)
        nodes.append(SkywayNode(k, lat, lon, pads=1))
    segments = tuple((k - 1, k, f.leg_m) for k in range(1, n + 1))
    return SkywayNetwork(nodes=tuple(nodes), segments=segments, name=f"{f.flight_id} turns")


def fly(f: EarlierFlight, profile_name: str = "paper", telemetry_hz: float = 2.0) -> FlownFlight:
    """Fly one earlier flight offline and return its 1-s vectors and energy samples.

    Parameters
    ----------
    f : EarlierFlight
        The flight.
    profile_name : str
        Energy profile of the airframe (:data:`companion.core.energy.PROFILES`).
    telemetry_hz : float
        The companion's telemetry rate (the live ``telemetry_hz``).
    """
    home = default_network().node(0)
    soft = None
    if f.onset_s is not None:
        soft = SoftFailureSpec(
            at_s=TAKEOFF_S + f.onset_s,
            multiplier=f.multiplier,
            precursor_s=PRECURSOR_S,
            precursor_vibration_m_s2=VIBRATION_M_S2,
        )
    cfg = VehicleConfig(
        sysid=f.drone_id,
        profile=PROFILES[profile_name],
        home_lat_deg=home.lat_deg,
        home_lon_deg=home.lon_deg,
        spec=DroneSpec(sysid=f.drone_id, payload_kg=f.payload_kg, soft_failure=soft),
        seed=f.seed,
        # an earlier flight starts from a vehicle long since powered up (GPS fix, EKF
        # converged); the live companion waits out the pre-arm period itself
        prearm_s=0.0,
    )
    vehicle = Vehicle(cfg, World(default_network()), epoch_unix_s=EPOCH_UNIX_S)
    telemetry = (*telemetry_requests(telemetry_hz), *((mid, -1.0) for mid in _NOT_READ))
    link = MavlinkEndpoint(EndpointConfig(vehicle_sysid=f.drone_id, telemetry=telemetry))
    view = VehicleView()
    ident = AutopilotIdentity()
    turns = turn_points(f, home)
    pilot = Pilot(turns, cruise_alt_m=CRUISE_ALT_M, identity=ident)
    leg = PlannedLeg(
        index=0,
        path=tuple(n.node_id for n in turns.nodes),
        phases=((f.duration_s, f.speed_m_s),),
        wait_before_s=0.0,
        decision="earlier flight",
        reason="old history",
        expected_arrival_s=f.duration_s,
    )
    origin = TAKEOFF_S - f.clock_offset_s
    win = FeatureWindow(origin_s=origin)
    vectors: list[tuple[float, tuple[float, ...]]] = []
    energy: list[tuple[float, float, float, float]] = []
    failed = 0
    started = False
    end_s = TAKEOFF_S + f.duration_s
    t = 0.0
    while t < end_s:
        t = round(t + STEP_S, 6)
        if not started and t >= TAKEOFF_S and view.has_position:
            pilot.start_leg(leg, t, view)
            started = True
        if started:
            for act in pilot.step(view, t, t):
                if isinstance(act, PositionTarget):
                    link.send_position_target(act, t)
                else:
                    link.send_command(act, t, supersede=True)
        for data in link.datagrams_to_send(t):
            vehicle.receive(data, t)
        for frame in vehicle.datagrams_to_send(t):
            for ev in link.feed(frame, t):
                if isinstance(ev, CommandFailed):
                    failed += 1
                    pilot.command_failed(ev.spec, ev.result, ev.at_s)
                if not isinstance(ev, MessageReceived):
                    continue
                msg = ev.message
                view.on_message(msg, ev.compid)
                ident.on_message(msg, ev.compid)
                for vec in win.add(msg, t):
                    vectors.append((vec.t_s, tuple(vec.values)))
                if ev.type == "SYS_STATUS" and started and t >= TAKEOFF_S:
                    bat = decode.sys_status(msg).battery
                    power = bat.power_w if bat.power_w is not None else 0.0  # 0 V: empty pack
                    pct = bat.remaining_pct if bat.remaining_pct is not None else 0.0
                    energy.append((t - origin, pct, power, view.groundspeed_m_s))
    for vec in win.flush():
        vectors.append((vec.t_s, tuple(vec.values)))
    onset = None if f.onset_s is None else f.onset_s + f.clock_offset_s
    return FlownFlight(f, vectors, energy, onset, failed)
