"""The mock vehicle: a sans-IO MAVLink 2 autopilot over point-mass physics and the energy model.

Feed it datagrams with :meth:`Vehicle.receive`, collect its datagrams with
:meth:`Vehicle.datagrams_to_send`, and ask :meth:`Vehicle.get_timer` when it next has something
to say. Time (simulated seconds) is always passed in; nothing here touches a socket or a clock.

The battery drains at :func:`companion.core.energy.power_w` for the vehicle's payload and airspeed
(plus the climb power ``m g v_up / η``), times the soft-failure multiplier once a failure has begun,
so the offline simulator, the companion and this mock agree on consumption.

Examples
--------
>>> from companion.core.skyway import default_network
>>> from sitl_mock.world import World
>>> world = World(default_network())
>>> v = Vehicle(VehicleConfig(sysid=1), world, epoch_unix_s=1.7e9)
>>> frames = v.datagrams_to_send(1.0)
>>> len(frames) > 10
True
>>> v.state().armed
False
"""

from __future__ import annotations

import logging
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from companion.core.energy import G_M_S2, PROFILES, DroneProfile, power_w
from companion.core.skyway import local_ne_m, offset_deg
from companion.mavlink.framing import Framer
from sitl_mock import commands, flight, missions, params, prearm, reboot, telemetry
from sitl_mock.battery import Battery
from sitl_mock.commands import INJECTED_MULTIPLIER
from sitl_mock.common import (
    GROUND_AMSL_M,
    HOVER_AIRSPEED_M_S,
    MAX_ALT_M,
    MAX_TARGET_DISTANCE_M,
    PHYSICS_DT_S,
    SIGNING_EPOCH_UNIX_S,
    M,
    Phase,
)
from sitl_mock.dynamics import Limits, PointMass, Wind
from sitl_mock.missions import Mission
from sitl_mock.modes import INITIAL_MODE, Autopilot, Behaviour, behaviour_of, mode_name
from sitl_mock.params import ParamTable
from sitl_mock.readiness import Readiness
from sitl_mock.routing import REPLY, Link, Outgoing
from sitl_mock.scenario import DroneSpec, GroundTruth, SoftFailureSpec
from sitl_mock.stats import Stats
from sitl_mock.telemetry import DEFAULT_INTERVALS_S, Streams, default_intervals
from sitl_mock.world import World

__all__ = [
    "DEFAULT_INTERVALS_S",
    "GROUND_AMSL_M",
    "HOVER_AIRSPEED_M_S",
    "INJECTED_MULTIPLIER",
    "MAX_ALT_M",
    "MAX_TARGET_DISTANCE_M",
    "PHYSICS_DT_S",
    "SIGNING_EPOCH_UNIX_S",
    "Phase",
    "Stats",
    "Vehicle",
    "VehicleConfig",
    "VehicleError",
    "VehicleState",
]

log = logging.getLogger(__name__)

_HANDLERS: dict[int, Callable[[Vehicle, Any], None]] = {
    M.MAVLINK_MSG_ID_COMMAND_LONG: commands.on_command_long,
    M.MAVLINK_MSG_ID_COMMAND_INT: commands.on_command_int,
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: commands.on_position_target,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: params.on_param_request_list,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: params.on_param_request_read,
    M.MAVLINK_MSG_ID_PARAM_SET: params.on_param_set,
    M.MAVLINK_MSG_ID_MISSION_COUNT: missions.on_mission_count,
    M.MAVLINK_MSG_ID_MISSION_ITEM_INT: missions.on_mission_item,
    M.MAVLINK_MSG_ID_MISSION_ITEM: missions.on_mission_item,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: missions.on_mission_request_list,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: missions.on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_REQUEST: missions.on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: missions.on_mission_clear,
    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: missions.on_mission_set_current,
    M.MAVLINK_MSG_ID_MISSION_ACK: lambda v, m: None,
    M.MAVLINK_MSG_ID_TIMESYNC: commands.on_timesync,
    M.MAVLINK_MSG_ID_HEARTBEAT: lambda v, m: None,
}
"""What the vehicle does with each accepted message (others are counted and ignored)."""


class VehicleError(ValueError):
    """Invalid vehicle configuration."""


@dataclass(frozen=True)
class VehicleConfig:
    """Static configuration of one mock vehicle."""

    sysid: int
    autopilot: Autopilot = Autopilot.ARDUPILOT
    profile: DroneProfile = PROFILES["paper"]
    home_lat_deg: float = 40.7580
    home_lon_deg: float = -73.9855
    start_node: int | None = None
    spec: DroneSpec | None = None
    wind: Wind = field(default_factory=Wind)
    seed: int = 1
    sign_key: bytes | None = None
    protocol_timeout_s: float = 1.5
    """Mission-protocol retry timeout in simulated seconds (scale with the speed-up)."""
    cruise_m_s: float | None = None
    """Default horizontal speed (None: the profile's base speed; ArduCopter's WPNAV_SPEED is
    this when given, else the airframe's top speed, :mod:`sitl_mock.param_defs`)."""
    limits: Limits | None = None
    strict: bool = True
    """Behave as strictly as the real stack (GUIDED-only takeoff and NaN rules on ArduPilot,
    the pre-arm period, mission item 0 = home, AUTO needing a takeoff item, position targets
    in GUIDED only); False: the old forgiving mock (no pre-arm period either)."""
    prearm_s: float = 10.0
    """Simulated seconds from boot until GPS fix, EKF and pre-arm checks are good (0: at once)."""
    reposition_supported: bool = True
    """False: answer DO_REPOSITION with UNSUPPORTED, as ArduCopter 4.0 and older do."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.prearm_s < 1e6):
            raise VehicleError(f"the pre-arm period must be 0..1e6 s, got {self.prearm_s!r}")
        if not 1 <= self.sysid <= 255:
            raise VehicleError(f"system id must be 1..255, got {self.sysid}")
        if self.sign_key is not None and len(self.sign_key) != 32:
            raise VehicleError(f"a signing key has 32 bytes, got {len(self.sign_key)}")


@dataclass(frozen=True)
class VehicleState:
    """A snapshot for tests and the swarm's log."""

    sysid: int
    time_s: float
    lat_deg: float
    lon_deg: float
    rel_alt_m: float
    ground_speed_m_s: float
    airspeed_m_s: float
    commanded_speed_m_s: float
    battery_pct: float
    power_w: float
    armed: bool
    mode: str
    phase: Phase
    node_id: int | None
    has_pad: bool
    soft_failure: bool
    multiplier: float


class Vehicle:
    """One mock autopilot (sans-IO)."""

    def __init__(
        self,
        config: VehicleConfig,
        world: World,
        epoch_unix_s: float,
        start_s: float = 0.0,
        truth: GroundTruth | None = None,
    ) -> None:
        self.config = config
        self.sysid = config.sysid
        self.autopilot = config.autopilot
        self.profile = config.profile
        self.world = world
        self.truth = truth
        self.epoch_unix_s = epoch_unix_s
        self.spec = config.spec if config.spec is not None else DroneSpec(sysid=config.sysid)
        self.payload_kg = self.spec.payload_kg
        self.home_lat_deg = config.home_lat_deg
        self.home_lon_deg = config.home_lon_deg
        self.boot_s = start_s
        """Where the physics clock starts (fixed); see ``booted_at_s`` for the autopilot's boot."""
        self.booted_at_s = start_s
        """When the simulated autopilot last (re)booted: ``time_boot_ms`` counts from here."""
        self.readiness = Readiness(config.prearm_s if config.strict else 0.0)
        self.prearm_said_s = start_s
        """When the failing pre-arm checks were last announced (ArduPilot repeats them)."""
        self._t = start_s
        self._steps = 0
        self.rng = random.Random(config.seed * 1009 + config.sysid)
        cruise = config.cruise_m_s if config.cruise_m_s is not None else self.profile.base_speed_m_s
        limits = config.limits or Limits(max_speed_m_s=self.profile.max_speed_m_s)
        self.airframe_max_m_s = limits.max_speed_m_s
        """The airframe's top speed at a 45° lean (the autopilot's parameters may cap it)."""
        self.airframe_accel_m_s2 = limits.max_accel_m_s2
        self.params = ParamTable.for_autopilot(
            self.autopilot,
            config.sysid,
            min(cruise, limits.max_speed_m_s),
            self.profile.battery_capacity_mah,
            limits.max_speed_m_s,
            limits.max_accel_m_s2,
            max(1, round(self.profile.battery_voltage_v / 3.8)),
            None if config.cruise_m_s is None else min(config.cruise_m_s, limits.max_speed_m_s),
        )
        self.pm = PointMass(limits, config.wind)
        self.pm.set_speed(self.params.cruise_m_s())
        self._apply_rate_params()
        self.battery = Battery.full(self.profile, self.spec.battery_pct / 100.0)
        self.armed = False
        self.custom_mode = INITIAL_MODE[self.autopilot]
        self.behaviour = behaviour_of(self.autopilot, self.custom_mode) or Behaviour.HOLD
        self.phase = Phase.LANDED
        self.landed_at_s: float | None = None
        self.armed_at_s: float | None = None
        """When it was armed on the ground and has not taken off since (auto-disarm)."""
        self.reboots = 0
        """How many times the simulated autopilot restarted (:meth:`reboot`)."""
        self.land_target: tuple[float, float] | None = None
        self.rtl_stage = 0
        self.soft: SoftFailureSpec | None = None
        self.soft_source = ""
        self.multiplier = 1.0
        self.stats = Stats()
        self.mission = Mission()
        self._outbox: list[Outgoing] = []
        self._link: Link | None = None
        """The link of the datagram being handled (replies go there), None otherwise."""
        self.streams = Streams(start_s, default_intervals(config.autopilot))
        self._last_cmd: dict[tuple[int, int], tuple[int, tuple[float, ...], int]] = {}
        self._yaw_rad = 0.0
        self._att = (0.0, 0.0, 0.0)
        self._att_rate = (0.0, 0.0, 0.0)
        self._xtrack_offset = (0.0, 0.0)
        self._track_start = (0.0, 0.0)
        self._pad_logged = False
        self._full_logged = False
        self._warned: dict[str, int] = {}
        self._text_id = 0
        self._tx = M.MAVLink(None, srcSystem=config.sysid, srcComponent=1)
        self._rx = M.MAVLink(None, srcSystem=config.sysid, srcComponent=1)
        self._rx.robust_parsing = True
        self._framer = Framer()
        if config.sign_key is not None:
            self._tx.signing.secret_key = config.sign_key
            self._tx.signing.sign_outgoing = True
            self._rx.signing.secret_key = config.sign_key
        if truth is not None:
            truth.add_drone(
                self.sysid,
                self.payload_kg,
                config.start_node if config.start_node is not None else -1,
                self.battery.remaining_pct,
            )

    # === public sans-IO interface ===============================================================

    def receive(self, data: bytes, now_s: float, src: Link | None = None) -> int:
        """Handle one datagram received at ``now_s``; returns how many messages were accepted.

        Parameters
        ----------
        data
            One datagram (whole MAVLink frames).
        now_s
            Simulated time.
        src
            The edge's name for the link it came in on; COMMAND_ACKs and other answers to
            what it holds are addressed to it (:mod:`sitl_mock.routing`). ``None``: to every link.
        """
        self.step(now_s)
        self._link = src
        try:
            return self._receive(data, now_s)
        finally:
            self._link = None

    def _receive(self, data: bytes, now_s: float) -> int:
        self.stats.datagrams_in += 1
        if self.spec.link_down(now_s):
            self.stats.link_dropped_in += 1
            return 0
        rx, fr = self._rx, self._framer
        bad_before, discarded_before = fr.bad_chunks, fr.discarded_bytes
        frames = fr.feed(data, datagram=True)  # one datagram holds whole frames
        for _ in range(fr.bad_chunks - bad_before):
            self._count("bad_frames", "garbage or a frame failing its CRC")
        if fr.discarded_bytes > discarded_before:
            self._count("truncated", f"{fr.discarded_bytes - discarded_before} trailing bytes")
        accepted = 0
        for frame in frames:
            try:
                msg = rx.decode(bytearray(frame.raw))  # checks the signature when signing
            except Exception as exc:  # pymavlink raises MAVError; never crash
                reason = str(getattr(exc, "message", exc))
                self._count("bad_signature" if "signature" in reason else "bad_frames", reason)
                continue
            if isinstance(msg, M.MAVLink_unknown):
                self._count("unknown_msgid", f"message id {msg.get_msgId()}")
                continue
            target = getattr(msg, "target_system", 0)
            tcomp = getattr(msg, "target_component", 0)
            if target not in (0, self.sysid) or tcomp not in (0, 1):
                self._count("other_target", f"{msg.get_type()} for {target}/{tcomp}")
                continue
            self.stats.messages_in += 1
            accepted += 1
            handler = _HANDLERS.get(msg.get_msgId())
            if handler is None:
                continue
            try:
                handler(self, msg)
            except Exception as exc:  # a malformed message must not stop the vehicle
                self._count("handler_errors", f"{msg.get_type()}: {exc!r}")
        return accepted

    def datagrams_to_send(self, now_s: float) -> list[bytes]:
        """Advance to ``now_s`` and return every frame (one MAVLink frame each) to send.

        For an edge with a single link; an edge with several uses :meth:`addressed_to_send`.
        """
        return [o.data for o in self.addressed_to_send(now_s)]

    def addressed_to_send(self, now_s: float) -> list[Outgoing]:
        """Advance to ``now_s`` and return the frames to send, each with the link it is for."""
        self.step(now_s)
        out, self._outbox = self._outbox, []
        if out and self.spec.link_down(now_s):
            self.stats.link_dropped_out += len(out)
            return []
        return out

    def get_timer(self) -> float | None:
        """Simulated time at which the vehicle next has something to send."""
        due = self.streams.next_s()
        dl = self.mission.upload_deadline_s
        if dl is not None and (due is None or dl < due):
            due = dl
        return due

    def step(self, now_s: float) -> None:
        """Advance physics and telemetry in fixed steps up to ``now_s``."""
        while self._t + PHYSICS_DT_S <= now_s + 1e-9:
            self._steps += 1
            self._t = self.boot_s + self._steps * PHYSICS_DT_S
            flight.physics(self, PHYSICS_DT_S)
            at = self.spec.reboot_at_s
            if at is not None and self.reboots == 0 and self._t >= at - 1e-9:
                reboot.reboot(self)  # the scenario's brown-out
            telemetry.tick(self)
            prearm.announce(self)
            missions.check_upload_timeout(self)
            self.stats.physics_steps += 1

    def reboot(self, now_s: float) -> None:
        """Restart the simulated autopilot at ``now_s`` (a brown-out; :mod:`sitl_mock.reboot`).

        ``time_boot_ms`` starts again from 0, it is disarmed in its initial mode, the pre-arm
        period runs again and streams are back to their defaults; in the air this is a hard
        failure. MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246) with param1 = 1 does the same.
        """
        self.step(now_s)
        reboot.reboot(self)

    @property
    def now_s(self) -> float:
        """The vehicle's simulated time."""
        return self._t

    def state(self) -> VehicleState:
        """Snapshot of the vehicle."""
        lat, lon = self._latlon()
        return VehicleState(
            sysid=self.sysid,
            time_s=self._t,
            lat_deg=lat,
            lon_deg=lon,
            rel_alt_m=self.pm.up_m,
            ground_speed_m_s=self.pm.ground_speed_m_s,
            airspeed_m_s=self.pm.airspeed_m_s,
            commanded_speed_m_s=self.pm.speed_m_s,
            battery_pct=self.battery.remaining_pct,
            power_w=self.battery.power_w,
            armed=self.armed,
            mode=mode_name(self.autopilot, self.custom_mode),
            phase=self.phase,
            node_id=self.world.node_of(self.sysid),
            has_pad=self.world.has_pad(self.sysid),
            soft_failure=self.soft is not None,
            multiplier=self.multiplier,
        )

    # === helpers ================================================================================

    def _count(self, what: str, detail: str) -> None:
        setattr(self.stats, what, getattr(self.stats, what) + 1)
        n = self._warned.get(what, 0) + 1
        self._warned[what] = n
        if n <= 5 or n % 1000 == 0:
            log.debug("vehicle %d: dropped (%s, #%d): %s", self.sysid, what, n, detail)

    def _latlon(self) -> tuple[float, float]:
        on, oe = self._xtrack_offset
        return offset_deg(
            self.home_lat_deg, self.home_lon_deg, self.pm.north_m + on, self.pm.east_m + oe
        )

    def _local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return local_ne_m(self.home_lat_deg, self.home_lon_deg, lat_deg, lon_deg)

    def _boot_ms(self) -> int:
        return max(0, round(self.since_boot_s * 1000.0)) & 0xFFFFFFFF

    @property
    def since_boot_s(self) -> float:
        """Simulated seconds since the autopilot (re)booted."""
        return self._t - self.booted_at_s

    @property
    def strict(self) -> bool:
        """Imitate the real stack's refusals (:attr:`VehicleConfig.strict`)."""
        return self.config.strict

    def _unix_us(self) -> int:
        return round((self.epoch_unix_s + self._t) * 1e6)

    def _emit(self, msg: Any, to: Link | None = REPLY) -> None:
        """Queue ``msg`` for link ``to`` (REPLY: the link being handled; None: every link)."""
        link = self._link if to is REPLY else to
        tx = self._tx
        if tx.signing.sign_outgoing:
            stamp = int((self.epoch_unix_s + self._t - SIGNING_EPOCH_UNIX_S) * 1e5)
            tx.signing.timestamp = max(tx.signing.timestamp, stamp)
        buf = msg.pack(tx)
        tx.seq = (tx.seq + 1) % 256
        self._outbox.append(Outgoing(bytes(buf), link))
        self.stats.messages_out += 1
        self.stats.bytes_out += len(buf)

    def _status_text(self, severity: int, text: str) -> None:
        """STATUSTEXT to every link; a text over 50 characters goes in chunks (MAVLink 2
        ``id`` / ``chunk_seq``, as PX4 and ArduPilot send long texts)."""
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self._emit(M.MAVLink_statustext_message(severity, data), to=None)
            return
        self._text_id = self._text_id % 65535 + 1
        for seq, i in enumerate(range(0, len(data), 50)):
            chunk = M.MAVLink_statustext_message(severity, data[i : i + 50], self._text_id, seq)
            self._emit(chunk, to=None)

    def _apply_rate_params(self) -> None:
        """The limits the autopilot's parameters set (see :meth:`ParamTable.top_speed_m_s`)."""
        lim = self.pm.limits
        self.pm.limits = Limits(
            max_speed_m_s=self.params.top_speed_m_s(self.airframe_max_m_s),
            max_accel_m_s2=self.params.accel_m_s2(self.airframe_accel_m_s2),
            climb_rate_m_s=self.params.climb_m_s(),
            descent_rate_m_s=self.params.descent_m_s(),
            land_rate_m_s=min(lim.land_rate_m_s, self.params.descent_m_s()),
            land_slow_alt_m=lim.land_slow_alt_m,
            max_vert_accel_m_s2=lim.max_vert_accel_m_s2,
        )
        self.pm.set_speed(self.pm.requested_m_s, self.pm.speed_is_airspeed)

    @property
    def in_air(self) -> bool:
        """Off the ground (or taking off)."""
        return self.phase in (Phase.TAKEOFF, Phase.AIRBORNE, Phase.LANDING, Phase.FALLING)

    @property
    def hard_failed(self) -> bool:
        """A hard failure happened (falling or stopped)."""
        return self.phase in (Phase.FALLING, Phase.STOPPED)

    def _flight_power_w(self) -> float:
        air = max(self.pm.airspeed_m_s, HOVER_AIRSPEED_M_S)
        p = power_w(self.profile, air, self.payload_kg)
        if self.pm.vu_m_s > 0.0:
            mass = self.profile.body_mass_kg + self.profile.battery_mass_kg + self.payload_kg
            p += mass * G_M_S2 * self.pm.vu_m_s / self.profile.power_efficiency
        return p * self.multiplier * self.spec.power_scale
