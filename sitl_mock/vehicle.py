"""The mock vehicle: a sans-IO MAVLink 2 autopilot over point-mass physics and the energy model.

Feed it datagrams with :meth:`Vehicle.receive`, collect its datagrams with
:meth:`Vehicle.datagrams_to_send`, and ask :meth:`Vehicle.get_timer` when it next has something
to say. Time (simulated seconds) is always passed in; nothing here touches a socket or a clock.

The battery drains at :func:`companion.core.energy.power_w` for the vehicle's payload and airspeed
(plus the climb power ``m g v_up / η``), times the soft-failure multiplier once a failure has begun,
so the offline simulator, the companion and this mock agree on consumption.

Examples
--------
>>> import os; os.environ.setdefault("MAVLINK20", "1")
'1'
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

import enum
import logging
import math
import os
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink2

from companion.core.energy import G_M_S2, PROFILES, DroneProfile, power_w
from companion.core.skyway import local_ne_m, offset_deg
from sitl_mock import signature
from sitl_mock.battery import Battery
from sitl_mock.dynamics import Limits, PointMass, Wind
from sitl_mock.modes import (
    INITIAL_MODE,
    Autopilot,
    Behaviour,
    behaviour_of,
    custom_mode,
    mode_name,
)
from sitl_mock.params import ParamTable
from sitl_mock.scenario import DroneSpec, GroundTruth, SoftFailureSpec
from sitl_mock.world import World

log = logging.getLogger(__name__)

M = mavlink2
PHYSICS_DT_S = 0.05
"""Physics step (20 Hz); telemetry intervals shorter than this are raised to it."""
HOVER_AIRSPEED_M_S = 0.1
"""Airspeed at which hover power is evaluated (the energy model needs a positive speed)."""
GROUND_AMSL_M = 10.0
"""Ground (and rooftop pad) altitude above mean sea level for every node."""
SIGNING_EPOCH_UNIX_S = 1420070400.0
"""MAVLink 2 signing timestamps count 10 µs units from 2015-01-01."""
MAX_TARGET_DISTANCE_M = 100_000.0
"""Position targets farther than this from home are denied."""
MAX_ALT_M = 1000.0
INJECTED_MULTIPLIER = {M.FAILURE_UNIT_SYSTEM_BATTERY: 2.0, M.FAILURE_UNIT_SYSTEM_MOTOR: 1.5}
"""Consumption multiplier of a soft failure injected with MAV_CMD_INJECT_FAILURE."""

# Default telemetry intervals (s); 0 = only on request.
DEFAULT_INTERVALS_S: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.2,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.2,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 0.1,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: 0.5,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.0,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
}

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
_PREARM = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
_RELATIVE_FRAMES = {
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
_AMSL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
_INT32_MAX = 2**31 - 1
_EARTH_MAG_NED_GAUSS = (0.20, -0.04, 0.45)  # about New York


class VehicleError(ValueError):
    """Invalid vehicle configuration."""


class Phase(enum.Enum):
    """Where the vehicle is in its flight."""

    LANDED = "landed"
    TAKEOFF = "takeoff"
    AIRBORNE = "airborne"
    LANDING = "landing"
    FALLING = "falling"
    """Hard failure: emergency descent."""
    STOPPED = "stopped"
    """Hard failure, on the ground: cannot be armed again."""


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
    """Default horizontal speed (None: the profile's base speed)."""
    limits: Limits | None = None

    def __post_init__(self) -> None:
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


@dataclass
class Stats:
    """Counters of what came in and went out; bad input is counted here and dropped."""

    datagrams_in: int = 0
    messages_in: int = 0
    bad_frames: int = 0
    """Bad CRC, bad length, bad prefix (random bytes)."""
    truncated: int = 0
    bad_signature: int = 0
    other_target: int = 0
    """Messages addressed to another system or component."""
    unknown_msgid: int = 0
    malformed: int = 0
    """Commands or messages with impossible fields."""
    unsupported_command: int = 0
    handler_errors: int = 0
    link_dropped_in: int = 0
    link_dropped_out: int = 0
    messages_out: int = 0
    bytes_out: int = 0
    physics_steps: int = 0

    def as_dict(self) -> dict[str, int]:
        """All counters."""
        return dict(self.__dict__)


@dataclass
class _Mission:
    items: list[Any] = field(default_factory=list)
    current: int = 0
    running: bool = False
    hold_until_s: float | None = None
    reached_sent: int = -1
    # upload state
    upload_count: int = 0
    upload_items: list[Any] = field(default_factory=list)
    upload_peer: tuple[int, int] = (0, 0)
    upload_deadline_s: float | None = None
    upload_retries: int = 0


@dataclass(frozen=True)
class _Cmd:
    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    """``None`` for COMMAND_LONG; the frame for COMMAND_INT (x, y in params[4:6] as 1e7 int)."""
    confirmation: int
    src: tuple[int, int]


_Result = tuple[int, Callable[[], None] | None]
"""A command handler's MAV_RESULT and an optional action to run after the ACK is queued."""


def _clamp_int(v: float, lo: int, hi: int) -> int:
    if not math.isfinite(v):
        return lo if v < 0 else hi
    return int(max(lo, min(hi, round(v))))


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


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
        self._t = start_s
        self._steps = 0
        self.rng = random.Random(config.seed * 1009 + config.sysid)
        cruise = config.cruise_m_s if config.cruise_m_s is not None else self.profile.base_speed_m_s
        limits = config.limits or Limits(max_speed_m_s=self.profile.max_speed_m_s)
        self.params = ParamTable.for_autopilot(
            self.autopilot,
            config.sysid,
            min(cruise, limits.max_speed_m_s),
            self.profile.battery_capacity_mah,
            limits.max_speed_m_s,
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
        self.land_target: tuple[float, float] | None = None
        self.rtl_stage = 0
        self.soft: SoftFailureSpec | None = None
        self.soft_source = ""
        self.multiplier = 1.0
        self.stats = Stats()
        self.mission = _Mission()
        self._outbox: list[bytes] = []
        self._intervals = dict(DEFAULT_INTERVALS_S)
        self._next_due = {mid: start_s for mid, iv in self._intervals.items() if iv > 0.0}
        self._min_due = start_s
        self._last_cmd: dict[tuple[int, int], tuple[int, tuple[float, ...], int]] = {}
        self._yaw_rad = 0.0
        self._att = (0.0, 0.0, 0.0)
        self._att_rate = (0.0, 0.0, 0.0)
        self._xtrack_offset = (0.0, 0.0)
        self._track_start = (0.0, 0.0)
        self._pad_logged = False
        self._full_logged = False
        self._warned: dict[str, int] = {}
        self._tx = M.MAVLink(None, srcSystem=config.sysid, srcComponent=1)
        self._rx = M.MAVLink(None, srcSystem=config.sysid, srcComponent=1)
        self._rx.robust_parsing = True
        if config.sign_key is not None:
            self._tx.signing.secret_key = config.sign_key
            self._tx.signing.sign_outgoing = True
            self._rx.signing.secret_key = config.sign_key
        self._handlers: dict[int, Callable[[Any], None]] = {
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._on_position_target,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            M.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            M.MAVLINK_MSG_ID_MISSION_COUNT: self._on_mission_count,
            M.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._on_mission_item,
            M.MAVLINK_MSG_ID_MISSION_ITEM: self._on_mission_item,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_mission_request_list,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._on_mission_request,
            M.MAVLINK_MSG_ID_MISSION_REQUEST: self._on_mission_request,
            M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_mission_clear,
            M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._on_mission_set_current,
            M.MAVLINK_MSG_ID_MISSION_ACK: lambda m: None,
            M.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            M.MAVLINK_MSG_ID_HEARTBEAT: lambda m: None,
        }
        if truth is not None:
            truth.add_drone(
                self.sysid,
                self.payload_kg,
                config.start_node if config.start_node is not None else -1,
                self.battery.remaining_pct,
            )

    # === public sans-IO interface ===============================================================

    def receive(self, data: bytes, now_s: float) -> int:
        """Handle one datagram received at ``now_s``; returns how many messages were accepted."""
        self.step(now_s)
        self.stats.datagrams_in += 1
        if self.spec.link_down(now_s):
            self.stats.link_dropped_in += 1
            return 0
        rx = self._rx
        try:
            msgs = rx.parse_buffer(data) or []
        except Exception as exc:  # pymavlink should not raise in robust mode; never crash
            self._count("bad_frames", f"parser error {exc!r}")
            msgs = []
        if rx.buf_len() > 0:
            self._count("truncated", f"{rx.buf_len()} trailing bytes")
        rx.buf = bytearray()
        rx.buf_index = 0
        rx.expected_length = M.HEADER_LEN_V1 + 2
        accepted = 0
        for msg in msgs:
            if isinstance(msg, M.MAVLink_bad_data):
                reason = str(getattr(msg, "reason", ""))
                if "signature" in reason:
                    self._count("bad_signature", reason)
                else:
                    self._count("bad_frames", reason)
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
            handler = self._handlers.get(msg.get_msgId())
            if handler is None:
                continue
            try:
                handler(msg)
            except Exception as exc:  # a malformed message must not stop the vehicle
                self._count("handler_errors", f"{msg.get_type()}: {exc!r}")
        return accepted

    def datagrams_to_send(self, now_s: float) -> list[bytes]:
        """Advance to ``now_s`` and return the frames (one MAVLink frame each) to send."""
        self.step(now_s)
        out, self._outbox = self._outbox, []
        if out and self.spec.link_down(now_s):
            self.stats.link_dropped_out += len(out)
            return []
        return out

    def get_timer(self) -> float | None:
        """Simulated time at which the vehicle next has something to send."""
        due = self._min_due if self._next_due else None
        dl = self.mission.upload_deadline_s
        if dl is not None and (due is None or dl < due):
            due = dl
        return due

    def step(self, now_s: float) -> None:
        """Advance physics and telemetry in fixed steps up to ``now_s``."""
        while self._t + PHYSICS_DT_S <= now_s + 1e-9:
            self._steps += 1
            self._t = self.boot_s + self._steps * PHYSICS_DT_S
            self._physics(PHYSICS_DT_S)
            self._telemetry()
            self.stats.physics_steps += 1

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
            log.info("vehicle %d: dropped (%s, #%d): %s", self.sysid, what, n, detail)

    def _latlon(self) -> tuple[float, float]:
        on, oe = self._xtrack_offset
        return offset_deg(
            self.home_lat_deg, self.home_lon_deg, self.pm.north_m + on, self.pm.east_m + oe
        )

    def _local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return local_ne_m(self.home_lat_deg, self.home_lon_deg, lat_deg, lon_deg)

    def _boot_ms(self) -> int:
        return max(0, round((self._t - self.boot_s) * 1000.0)) & 0xFFFFFFFF

    def _unix_us(self) -> int:
        return round((self.epoch_unix_s + self._t) * 1e6)

    def _emit(self, msg: Any) -> None:
        tx = self._tx
        if tx.signing.sign_outgoing:
            stamp = int((self.epoch_unix_s + self._t - SIGNING_EPOCH_UNIX_S) * 1e5)
            tx.signing.timestamp = max(tx.signing.timestamp, stamp)
        buf = msg.pack(tx)
        tx.seq = (tx.seq + 1) % 256
        self._outbox.append(bytes(buf))
        self.stats.messages_out += 1
        self.stats.bytes_out += len(buf)

    def _status_text(self, severity: int, text: str) -> None:
        self._emit(M.MAVLink_statustext_message(severity, text[:50].encode("ascii", "replace")))

    def _apply_rate_params(self) -> None:
        lim = self.pm.limits
        self.pm.limits = Limits(
            max_speed_m_s=lim.max_speed_m_s,
            max_accel_m_s2=lim.max_accel_m_s2,
            climb_rate_m_s=self.params.climb_m_s(),
            descent_rate_m_s=self.params.descent_m_s(),
            land_rate_m_s=min(lim.land_rate_m_s, self.params.descent_m_s()),
            land_slow_alt_m=lim.land_slow_alt_m,
            max_vert_accel_m_s2=lim.max_vert_accel_m_s2,
        )

    @property
    def in_air(self) -> bool:
        """Off the ground (or taking off)."""
        return self.phase in (Phase.TAKEOFF, Phase.AIRBORNE, Phase.LANDING, Phase.FALLING)

    @property
    def hard_failed(self) -> bool:
        """A hard failure happened (falling or stopped)."""
        return self.phase in (Phase.FALLING, Phase.STOPPED)

    # === physics, battery, charging, faults =====================================================

    def _flight_power_w(self) -> float:
        air = max(self.pm.airspeed_m_s, HOVER_AIRSPEED_M_S)
        p = power_w(self.profile, air, self.payload_kg)
        if self.pm.vu_m_s > 0.0:
            mass = self.profile.body_mass_kg + self.profile.battery_mass_kg + self.payload_kg
            p += mass * G_M_S2 * self.pm.vu_m_s / self.profile.power_efficiency
        return p * self.multiplier

    def _physics(self, dt: float) -> None:
        t = self._t
        spec_soft = self.spec.soft_failure
        if spec_soft is not None and self.soft is None and t >= spec_soft.at_s - 1e-9:
            self._begin_soft_failure(spec_soft, "scenario")
        if self.phase in (Phase.LANDED, Phase.STOPPED):
            self._ground(dt)
        else:
            self._fly(dt)
        if self.truth is not None:
            self.truth.battery(self.sysid, t, self.battery.remaining_pct)

    def _ground(self, dt: float) -> None:
        self.pm.stop()
        if self.phase is Phase.STOPPED:
            self.battery.idle()
            return
        if self.armed and self.landed_at_s is not None:
            delay = self.params.disarm_delay_s()
            if delay > 0 and self._t - self.landed_at_s >= delay:
                self.armed = False
        if self.world.has_pad(self.sysid):
            if not self._pad_logged:
                self._pad_logged = True
                self._truth_charging("pad")
            if self.battery.soc < 1.0:
                self.battery.charge(self.profile.charger_power_w, dt)
            else:
                self.battery.idle()
                if not self._full_logged:
                    self._full_logged = True
                    self._truth_charging("full")
        else:
            self.battery.idle()
        if self.battery.empty and self.phase is Phase.LANDED and not self.world.has_pad(self.sysid):
            self._hard_failure("battery empty")

    def _fly(self, dt: float) -> None:
        pm = self.pm
        if self.phase is not Phase.FALLING:
            self._guide()
        pm.step(dt)
        self._update_attitude(dt)
        self._update_signature()
        self.battery.drain(self._flight_power_w() if self.phase is not Phase.FALLING else 0.0, dt)
        if self.battery.empty and self.phase is not Phase.FALLING:
            self._hard_failure("battery empty")
        if self.phase is Phase.TAKEOFF and abs(pm.up_m - pm.target_up_m) < 0.3:
            self.phase = Phase.AIRBORNE
            if self.autopilot is Autopilot.PX4 and self.behaviour is Behaviour.TAKEOFF:
                self._set_behaviour(Behaviour.HOLD)
        if self.phase in (Phase.LANDING, Phase.FALLING) and pm.up_m <= 0.0 and pm.vu_m_s >= 0.0:
            self._touchdown()

    def _guide(self) -> None:
        """Per-step targets of the current behaviour."""
        pm = self.pm
        if self.behaviour is Behaviour.MISSION and self.mission.running:
            self._run_mission()
        if self.behaviour is Behaviour.RTL and self.phase is not Phase.LANDING:
            rtl_alt = max(self.params.rtl_alt_m(), 0.0)
            if self.rtl_stage == 0:
                pm.set_target(pm.north_m, pm.east_m, max(pm.up_m, rtl_alt))
                if pm.up_m >= rtl_alt - 0.5:
                    self.rtl_stage = 1
            if self.rtl_stage == 1:
                pm.set_target(0.0, 0.0, max(pm.target_up_m, rtl_alt))
                if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                    self._start_landing(None)
        if self.phase is Phase.LANDING:
            if self.land_target is not None:
                n, e = self.land_target
                pm.set_target(n, e, pm.up_m)
                if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                    self.land_target = None
            else:
                pm.hold_vertical = True
                pm.target_up_m = -1.0

    def _start_landing(self, target: tuple[float, float] | None) -> None:
        self.phase = Phase.LANDING
        self.land_target = target
        self.pm.hold_vertical = False
        if target is None:
            self.pm.set_target(self.pm.north_m, self.pm.east_m, -1.0)
            self.pm.hold_vertical = True

    def _touchdown(self) -> None:
        pm = self.pm
        pm.up_m = 0.0
        pm.stop()
        pm.hold_vertical = False
        pm.hold_here()
        self.landed_at_s = self._t
        if self.phase is Phase.FALLING:
            self.phase = Phase.STOPPED
            self.armed = False
            self.battery.idle()
            return
        self.phase = Phase.LANDED
        if self.behaviour is Behaviour.MISSION and self.mission.running:
            self._mission_reached(self.mission.current)
            self.mission.running = False
        lat, lon = self._latlon()
        near = self.world.nearest_node(lat, lon)
        if near is not None and self.world.node_of(self.sysid) is None:
            got = self.world.arrive(near[0], self.sysid)
            self._pad_logged = False
            self._full_logged = False
            self._truth_charging("arrive", node=near[0], pad=got)
            if got:
                self._pad_logged = True
                self._truth_charging("pad")

    _CHARGING_TEXT: ClassVar[dict[str, str]] = {
        "arrive": "Landed at node {node}: waiting for a pad",
        "pad": "Charging on a pad at node {node}",
        "full": "Battery full at node {node}",
        "leave": "Left node {node}",
    }

    def _truth_charging(self, event: str, **extra: Any) -> None:
        """A charging-stop event: STATUSTEXT to the link, and a ground-truth record."""
        node = extra.pop("node", self.world.node_of(self.sysid))
        if not (event == "arrive" and extra.get("pad")):
            text = self._CHARGING_TEXT[event].format(node=node)
            self._status_text(M.MAV_SEVERITY_INFO, text)
        if self.truth is None:
            return
        self.truth.charging(
            self.sysid,
            {
                "event": event,
                "node": node,
                "time_s": round(self._t, 3),
                "battery_pct": round(self.battery.remaining_pct, 3),
                **extra,
            },
        )

    def _begin_soft_failure(self, spec: SoftFailureSpec, source: str) -> None:
        self.soft = spec
        self.soft_source = source
        self.multiplier = spec.multiplier
        if self.truth is not None:
            self.truth.soft_failure(self.sysid, self._t, spec.multiplier, source)
        log.info("vehicle %d: soft failure (x%.2f, %s)", self.sysid, spec.multiplier, source)

    def _hard_failure(self, cause: str) -> None:
        if self.hard_failed:
            return
        if self.truth is not None:
            self.truth.hard_failure(self.sysid, self._t, cause)
        log.info("vehicle %d: hard failure (%s)", self.sysid, cause)
        self._status_text(M.MAV_SEVERITY_EMERGENCY, f"Hard failure: {cause}")
        if self.in_air:
            self.phase = Phase.FALLING
            self.pm.vertical_rate_m_s = self.pm.limits.descent_rate_m_s
            self.pm.hold_vertical = True
            self.pm.set_target(self.pm.north_m, self.pm.east_m, -1.0)
        else:
            self.phase = Phase.STOPPED
            self.armed = False
        self.mission.running = False

    def _update_attitude(self, dt: float) -> None:
        pm = self.pm
        if pm.ground_speed_m_s > 0.5:
            self._yaw_rad = pm.course_rad()
        mass = self.profile.body_mass_kg + self.profile.battery_mass_kg + self.payload_kg
        cd_area = (
            self.profile.cd_area_body_m2
            + self.profile.cd_area_battery_m2
            + self.profile.cd_area_payload_m2_per_kg * self.payload_kg
        )
        air = pm.airspeed_m_s
        drag_acc = 0.5 * self.profile.air_density_kg_m3 * air * air * cd_area / mass
        roll, pitch = pm.attitude_rad(drag_acc, self._yaw_rad)
        if self.soft is not None:
            # ALFA-like wobble after a fault: a few degrees at about 1 Hz.
            k = min(self.soft.imu_noise_scale, 10.0) * 0.01
            roll += k * math.sin(2.0 * math.pi * 1.1 * self._t)
            pitch += k * math.cos(2.0 * math.pi * 0.9 * self._t)
        old = self._att
        new = (roll, pitch, self._yaw_rad)
        rates = []
        for a, b in zip(old, new, strict=True):
            d = (b - a + math.pi) % (2.0 * math.pi) - math.pi
            rates.append(d / dt)
        self._att = new
        self._att_rate = (rates[0], rates[1], rates[2])

    def _update_signature(self) -> None:
        """Cross-track oscillation after a soft failure (applied to all position telemetry)."""
        if self.soft is None or self.soft.xtrack_error_m <= 0.0 or self.pm.ground_speed_m_s < 0.5:
            self._xtrack_offset = (0.0, 0.0)
            return
        amp = self.soft.xtrack_error_m * math.sin(2.0 * math.pi * self._t / 8.0)
        c = self.pm.course_rad()
        self._xtrack_offset = (-math.sin(c) * amp, math.cos(c) * amp)

    # === telemetry ==============================================================================

    def _telemetry(self) -> None:
        t = self._t
        if t + 1e-9 >= self._min_due:
            for mid, due in list(self._next_due.items()):
                if due <= t + 1e-9:
                    self._send_message(mid)
                    iv = self._intervals[mid]
                    nxt = due + iv
                    self._next_due[mid] = nxt if nxt > t else t + iv
            self._min_due = min(self._next_due.values(), default=math.inf)
        m = self.mission
        if m.upload_deadline_s is not None and t >= m.upload_deadline_s:
            self._mission_upload_retry()

    def _send_message(self, mid: int) -> bool:
        """Emit message ``mid`` now; False if the vehicle does not produce it."""
        fn = self._producers.get(mid)
        if fn is None:
            return False
        fn(self)
        return True

    def _heartbeat(self) -> None:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.behaviour is not Behaviour.HOLD or self.autopilot is Autopilot.PX4:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.behaviour is Behaviour.MISSION:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if self.hard_failed:
            status = M.MAV_STATE_EMERGENCY
        elif self.battery.remaining_pct < 10.0 and self.in_air:
            status = M.MAV_STATE_CRITICAL
        elif self.armed or self.in_air:
            status = M.MAV_STATE_ACTIVE
        else:
            status = M.MAV_STATE_STANDBY
        ap = (
            M.MAV_AUTOPILOT_ARDUPILOTMEGA
            if self.autopilot is Autopilot.ARDUPILOT
            else M.MAV_AUTOPILOT_PX4
        )
        self._emit(
            M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, ap, base, self.custom_mode, status, 3)
        )

    def _sys_status(self) -> None:
        b = self.battery
        health = _SENSORS if not self.hard_failed else _SENSORS & ~M.MAV_SYS_STATUS_SENSOR_BATTERY
        prearm = _PREARM if (not self.hard_failed and not b.empty) else 0
        self._emit(
            M.MAVLink_sys_status_message(
                _SENSORS | _PREARM,
                _SENSORS | _PREARM,
                health | prearm,
                250,
                _clamp_int(b.voltage_v * 1000.0, 0, 65534),
                _clamp_int(b.current_a * 100.0, -32768, 32767),
                _clamp_int(b.remaining_pct, 0, 100),
                0,
                self.stats.bad_frames & 0xFFFF,
                0,
                0,
                0,
                0,
            )
        )

    def _battery_status(self) -> None:
        b = self.battery
        cells = 4
        cell_mv = _clamp_int(b.voltage_v * 1000.0 / cells, 0, 65534)
        voltages = [cell_mv] * cells + [65535] * 6
        if self.hard_failed or b.empty:
            charge_state = M.MAV_BATTERY_CHARGE_STATE_EMERGENCY
        elif b.remaining_pct < 10.0:
            charge_state = M.MAV_BATTERY_CHARGE_STATE_CRITICAL
        elif b.remaining_pct < 20.0:
            charge_state = M.MAV_BATTERY_CHARGE_STATE_LOW
        elif b.power_w < 0.0:
            charge_state = M.MAV_BATTERY_CHARGE_STATE_CHARGING
        else:
            charge_state = M.MAV_BATTERY_CHARGE_STATE_OK
        remaining_s = 0
        if b.power_w > 0.0:
            remaining_s = _clamp_int(b.energy_j / b.power_w, 0, 2**31 - 1)
        current_a = b.current_a
        ripple = signature.current_ripple(self.spec.soft_failure, self._t) if self.in_air else 0.0
        if ripple > 0.0:  # motor-current ripple of a wearing motor (the energy is not touched)
            current_a *= 1.0 + self.rng.gauss(0.0, ripple)
        self._emit(
            M.MAVLink_battery_status_message(
                0,
                M.MAV_BATTERY_FUNCTION_ALL,
                M.MAV_BATTERY_TYPE_LIPO,
                2500,
                voltages,
                _clamp_int(current_a * 100.0, -32768, 32767),
                _clamp_int(b.consumed_mah, 0, 2**31 - 1),
                _clamp_int(b.consumed_j / 100.0, 0, 2**31 - 1),
                _clamp_int(b.remaining_pct, 0, 100),
                remaining_s,
                charge_state,
                [0, 0, 0, 0],
                0,
                0,
            )
        )

    def _measured_airspeed(self) -> float:
        air = self.pm.airspeed_m_s
        if self.soft is not None and self.soft.airspeed_error_m_s > 0.0 and self.in_air:
            air += self.soft.airspeed_error_m_s * (
                0.5 + 0.5 * math.sin(2.0 * math.pi * self._t / 5.0)
            )
            air += self.rng.gauss(0.0, 0.2 * self.soft.airspeed_error_m_s)
        return max(0.0, air)

    def _vfr_hud(self) -> None:
        pm = self.pm
        hdg = _clamp_int(math.degrees(self._yaw_rad) % 360.0, 0, 359)
        throttle = 0
        if self.in_air and self.phase is not Phase.FALLING:
            hover = power_w(self.profile, HOVER_AIRSPEED_M_S, self.payload_kg)
            throttle = _clamp_int(50.0 * self.battery.power_w / max(hover, 1.0), 0, 100)
        self._emit(
            M.MAVLink_vfr_hud_message(
                self._measured_airspeed(),
                pm.ground_speed_m_s,
                hdg,
                throttle,
                GROUND_AMSL_M + pm.up_m,
                pm.vu_m_s,
            )
        )

    def _attitude(self) -> None:
        r, p, y = self._att
        rr, pr, yr = self._att_rate
        self._emit(M.MAVLink_attitude_message(self._boot_ms(), r, p, y, rr, pr, yr))

    def _global_position_int(self) -> None:
        lat, lon = self._latlon()
        pm = self.pm
        self._emit(
            M.MAVLink_global_position_int_message(
                self._boot_ms(),
                _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000),
                _clamp_int((GROUND_AMSL_M + pm.up_m) * 1000.0, -(2**31), 2**31 - 1),
                _clamp_int(pm.up_m * 1000.0, -(2**31), 2**31 - 1),
                _clamp_int(pm.vn_m_s * 100.0, -32768, 32767),
                _clamp_int(pm.ve_m_s * 100.0, -32768, 32767),
                _clamp_int(-pm.vu_m_s * 100.0, -32768, 32767),
                _clamp_int(math.degrees(self._yaw_rad) % 360.0 * 100.0, 0, 35999),
            )
        )

    def _local_position_ned(self) -> None:
        pm = self.pm
        on, oe = self._xtrack_offset
        self._emit(
            M.MAVLink_local_position_ned_message(
                self._boot_ms(),
                pm.north_m + on,
                pm.east_m + oe,
                -pm.up_m,
                pm.vn_m_s,
                pm.ve_m_s,
                -pm.vu_m_s,
            )
        )

    def _pressure_hpa(self) -> tuple[float, float]:
        h = GROUND_AMSL_M + self.pm.up_m
        p = 1013.25 * (1.0 - 2.25577e-5 * h) ** 5.25588
        temp_c = 15.0 - 0.0065 * h
        return p, temp_c

    def _imu_noise(self) -> float:
        return 1.0 if self.soft is None else max(1.0, self.soft.imu_noise_scale)

    def _highres_imu(self) -> None:
        pm = self.pm
        r, p, y = self._att
        k = self._imu_noise()
        g = self.rng.gauss
        # Specific force in NED (acceleration minus gravity), rotated into the body frame.
        fn, fe, fd = pm.an_m_s2, pm.ae_m_s2, -pm.au_m_s2 - G_M_S2
        if not self.in_air:
            fn, fe, fd = 0.0, 0.0, -G_M_S2
        body = _ned_to_body((fn, fe, fd), r, p, y)
        mag = _ned_to_body(_EARTH_MAG_NED_GAUSS, r, p, y)
        rr, pr, yr = self._att_rate
        press, temp = self._pressure_hpa()
        sa, sg, sm = 0.05 * k, 0.004 * k, 0.003 * k
        if self.in_air:  # the precursor of a scenario soft failure: a worn motor vibrates
            wear = self.spec.soft_failure
            f = signature.noise_factor(wear, self._t)
            sa, sg = sa * f, sg * f
            off = signature.vibration_offset_m_s2(wear, self._t)
            body = (body[0] + off[0], body[1] + off[1], body[2] + off[2])
        self._emit(
            M.MAVLink_highres_imu_message(
                self._unix_us(),
                body[0] + g(0.0, sa),
                body[1] + g(0.0, sa),
                body[2] + g(0.0, sa),
                rr + g(0.0, sg),
                pr + g(0.0, sg),
                yr + g(0.0, sg),
                mag[0] + g(0.0, sm),
                mag[1] + g(0.0, sm),
                mag[2] + g(0.0, sm),
                press + g(0.0, 0.01),
                0.5 * 1.225 * self._measured_airspeed() ** 2 / 100.0,
                GROUND_AMSL_M + pm.up_m + g(0.0, 0.1),
                temp + g(0.0, 0.05),
                0x1FFF,
                0,
            )
        )

    def _scaled_pressure(self) -> None:
        press, temp = self._pressure_hpa()
        self._emit(
            M.MAVLink_scaled_pressure_message(
                self._boot_ms(),
                press + self.rng.gauss(0.0, 0.01),
                0.5 * 1.225 * self._measured_airspeed() ** 2 / 100.0,
                _clamp_int(temp * 100.0, -32768, 32767),
                0,
            )
        )

    def _nav_controller_output(self) -> None:
        pm = self.pm
        dn = pm.target_north_m - pm.north_m
        de = pm.target_east_m - pm.east_m
        bearing = math.degrees(math.atan2(de, dn)) if math.hypot(dn, de) > 0.1 else 0.0
        # Cross-track error: offset from the straight line start -> target, plus the wobble.
        sn, se = self._track_start
        ln, le = pm.target_north_m - sn, pm.target_east_m - se
        length = math.hypot(ln, le)
        xtrack = 0.0
        if length > 1.0:
            xtrack = ((pm.north_m - sn) * le - (pm.east_m - se) * ln) / length
        on, oe = self._xtrack_offset
        if on or oe:
            xtrack += math.hypot(on, oe) * (
                1.0 if math.sin(2 * math.pi * self._t / 8.0) >= 0 else -1.0
            )
        aspd_error = 0.0
        if self.in_air and pm.horizontal_distance_m > 1.0:
            aspd_error = pm.speed_m_s - self._measured_airspeed()
        r, p, _ = self._att
        self._emit(
            M.MAVLink_nav_controller_output_message(
                math.degrees(r),
                math.degrees(p),
                _clamp_int(bearing, -180, 360),
                _clamp_int(bearing, -180, 360),
                _clamp_int(pm.horizontal_distance_m, 0, 65535),
                pm.target_up_m - pm.up_m if self.in_air else 0.0,
                aspd_error,
                xtrack,
            )
        )

    def _extended_sys_state(self) -> None:
        if self.phase is Phase.TAKEOFF:
            landed = M.MAV_LANDED_STATE_TAKEOFF
        elif self.phase in (Phase.LANDING, Phase.FALLING):
            landed = M.MAV_LANDED_STATE_LANDING
        elif self.phase is Phase.AIRBORNE:
            landed = M.MAV_LANDED_STATE_IN_AIR
        else:
            landed = M.MAV_LANDED_STATE_ON_GROUND
        self._emit(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, landed))

    def _gps_raw_int(self) -> None:
        lat, lon = self._latlon()
        pm = self.pm
        self._emit(
            M.MAVLink_gps_raw_int_message(
                self._unix_us(),
                M.GPS_FIX_TYPE_3D_FIX,
                _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000),
                _clamp_int((GROUND_AMSL_M + pm.up_m) * 1000.0, -(2**31), 2**31 - 1),
                80,
                120,
                _clamp_int(pm.ground_speed_m_s * 100.0, 0, 65534),
                _clamp_int(math.degrees(pm.course_rad()) % 360.0 * 100.0, 0, 35999),
                14,
            )
        )

    def _home_position(self) -> None:
        self._emit(
            M.MAVLink_home_position_message(
                _clamp_int(self.home_lat_deg * 1e7, -900000000, 900000000),
                _clamp_int(self.home_lon_deg * 1e7, -1800000000, 1800000000),
                int(GROUND_AMSL_M * 1000),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                self._unix_us(),
            )
        )

    def _autopilot_version(self) -> None:
        if self.autopilot is Autopilot.ARDUPILOT:
            sw = (4 << 24) | (5 << 16) | (7 << 8) | 255  # 4.5.7 official
        else:
            sw = (1 << 24) | (15 << 16) | (0 << 8) | 255  # 1.15.0
        self._emit(
            M.MAVLink_autopilot_version_message(
                _CAPABILITIES,
                sw,
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0,
                0,
                0x5E17_0000 + self.sysid,
                [0] * 18,
            )
        )

    def _system_time(self) -> None:
        self._emit(M.MAVLink_system_time_message(self._unix_us(), self._boot_ms()))

    def _mission_current(self) -> None:
        m = self.mission
        if not m.items:
            state = M.MISSION_STATE_NO_MISSION
        elif m.running:
            state = M.MISSION_STATE_ACTIVE
        elif m.current >= len(m.items):
            state = M.MISSION_STATE_COMPLETE
        else:
            state = M.MISSION_STATE_NOT_STARTED
        self._emit(M.MAVLink_mission_current_message(min(m.current, 65535), len(m.items), state, 0))

    _producers: ClassVar[dict[int, Callable[[Vehicle], None]]] = {
        M.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
        M.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
        M.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
        M.MAVLINK_MSG_ID_VFR_HUD: _vfr_hud,
        M.MAVLINK_MSG_ID_ATTITUDE: _attitude,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position_int,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position_ned,
        M.MAVLINK_MSG_ID_HIGHRES_IMU: _highres_imu,
        M.MAVLINK_MSG_ID_SCALED_PRESSURE: _scaled_pressure,
        M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: _nav_controller_output,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
        M.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw_int,
        M.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
        M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
        M.MAVLINK_MSG_ID_SYSTEM_TIME: _system_time,
        M.MAVLINK_MSG_ID_MISSION_CURRENT: _mission_current,
    }

    # === commands ===============================================================================

    def _on_command_long(self, m: Any) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        src = (m.get_srcSystem(), m.get_srcComponent())
        self._command(_Cmd(m.command, p, None, m.confirmation, src))

    def _on_command_int(self, m: Any) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        src = (m.get_srcSystem(), m.get_srcComponent())
        self._command(_Cmd(m.command, p, m.frame, 0, src))

    def _ack(self, cmd: _Cmd, result: int) -> None:
        self._emit(M.MAVLink_command_ack_message(cmd.command, result, 0, 0, cmd.src[0], cmd.src[1]))

    def _command(self, cmd: _Cmd) -> None:
        last = self._last_cmd.get(cmd.src)
        if (
            last is not None
            and cmd.confirmation > 0
            and last[0] == cmd.command
            and _same(last[1], cmd.params)
        ):
            self._ack(cmd, last[2])  # a retry of a command already executed: same answer
            return
        handler = self._commands.get(cmd.command)
        if handler is None:
            self._count("unsupported_command", f"command {cmd.command}")
            result = M.MAV_RESULT_UNSUPPORTED
            after = None
        else:
            result, after = handler(self, cmd)
            if result == M.MAV_RESULT_DENIED:
                log.debug("vehicle %d: command %d denied", self.sysid, cmd.command)
        self._last_cmd[cmd.src] = (cmd.command, cmd.params, result)
        self._ack(cmd, result)
        if after is not None:
            after()

    def _malformed(self, cmd: _Cmd, what: str) -> tuple[int, None]:
        self._count("malformed", f"command {cmd.command}: {what}")
        return M.MAV_RESULT_DENIED, None

    def _cmd_arm(self, cmd: _Cmd) -> _Result:
        p1, p2 = cmd.params[0], cmd.params[1]
        if not _finite(p1) or p1 not in (0.0, 1.0):
            return self._malformed(cmd, f"arm param1 {p1!r}")
        force = _finite(p2) and int(p2) in (21196, 2989)
        if p1 == 1.0:
            if self.hard_failed or self.battery.empty:
                return M.MAV_RESULT_FAILED, None
            if not self.armed:
                self.armed = True
                self.landed_at_s = None  # auto-disarm applies after a landing only
            return M.MAV_RESULT_ACCEPTED, None
        if self.in_air and self.phase is not Phase.FALLING:
            if not force:
                return M.MAV_RESULT_DENIED, None
            self.armed = False
            self._hard_failure("disarmed in flight")
            return M.MAV_RESULT_ACCEPTED, None
        self.armed = False
        return M.MAV_RESULT_ACCEPTED, None

    def _cmd_set_mode(self, cmd: _Cmd) -> _Result:
        p1, p2, p3 = cmd.params[0], cmd.params[1], cmd.params[2]
        if not _finite(p1, p2):
            return self._malformed(cmd, "mode params")
        if not int(p1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED, None
        if self.autopilot is Autopilot.ARDUPILOT:
            mode = int(p2)
        else:
            sub = int(p3) if _finite(p3) else 0
            mode = (int(p2) << 16) | (sub << 24)
        behaviour = behaviour_of(self.autopilot, mode)
        if behaviour is None:
            return M.MAV_RESULT_DENIED, None
        if self.hard_failed:
            return M.MAV_RESULT_TEMPORARILY_REJECTED, None
        if behaviour is Behaviour.TAKEOFF and not self.in_air:
            if not self.armed:
                return M.MAV_RESULT_DENIED, None
            self.custom_mode = mode
            self.behaviour = behaviour
            self._takeoff(self.params.takeoff_alt_m())
            return M.MAV_RESULT_ACCEPTED, None
        self.custom_mode = mode
        self._enter(behaviour)
        return M.MAV_RESULT_ACCEPTED, None

    def _set_behaviour(self, behaviour: Behaviour) -> None:
        self.custom_mode = custom_mode(self.autopilot, behaviour)
        self.behaviour = behaviour

    def _enter(self, behaviour: Behaviour) -> None:
        """Start doing what a newly selected mode does."""
        self.behaviour = behaviour
        if not self.in_air:
            if behaviour is Behaviour.MISSION and self.armed and self.mission.items:
                self._start_mission()
            return
        if behaviour is Behaviour.LAND:
            self._start_landing(None)
        elif behaviour is Behaviour.RTL:
            self.rtl_stage = 0
            if self.phase is Phase.LANDING:
                self.phase = Phase.AIRBORNE
        elif behaviour is Behaviour.MISSION:
            if self.phase is Phase.LANDING:
                self.phase = Phase.AIRBORNE
            if self.mission.items:
                self._start_mission()
        else:
            if self.phase is Phase.LANDING:
                self.phase = Phase.AIRBORNE
                self.pm.hold_vertical = False
            self.pm.hold_here()

    def _takeoff(self, rel_alt_m: float) -> None:
        if self.world.node_of(self.sysid) is not None:
            node = self.world.node_of(self.sysid)
            self.world.leave(self.sysid)
            self._truth_charging("leave", node=node)
        self.phase = Phase.TAKEOFF
        self.pm.hold_vertical = False
        self.pm.vertical_rate_m_s = None
        self.pm.set_target(self.pm.north_m, self.pm.east_m, rel_alt_m)
        self._track_start = (self.pm.north_m, self.pm.east_m)

    def _alt_rel(self, z: float, frame: int | None, default_relative: bool) -> float | None:
        """Relative altitude of a command's altitude in ``frame`` (None: unsupported frame)."""
        if frame is None:
            return z if default_relative else z - GROUND_AMSL_M
        if frame in _RELATIVE_FRAMES:
            return z
        if frame in _AMSL_FRAMES:
            return z - GROUND_AMSL_M
        return None

    def _cmd_takeoff(self, cmd: _Cmd) -> _Result:
        z = cmd.params[6]
        if self.hard_failed:
            return M.MAV_RESULT_FAILED, None
        if not self.armed:
            return M.MAV_RESULT_FAILED, None
        if self.in_air:
            return (
                M.MAV_RESULT_FAILED if self.phase is not Phase.TAKEOFF else M.MAV_RESULT_ACCEPTED,
                None,
            )
        if _finite(z):
            rel = self._alt_rel(z, cmd.frame, self.autopilot is Autopilot.ARDUPILOT)
            if rel is None:
                return M.MAV_RESULT_DENIED, None
        else:
            rel = self.params.takeoff_alt_m()
        if not 0.5 <= rel <= MAX_ALT_M:
            return M.MAV_RESULT_DENIED, None
        if self.autopilot is Autopilot.PX4 or self.behaviour is not Behaviour.MISSION:
            self._set_behaviour(Behaviour.TAKEOFF)
        self._takeoff(rel)
        return M.MAV_RESULT_ACCEPTED, None

    def _target_latlon(self, cmd: _Cmd) -> tuple[float, float] | str | None:
        """Lat/lon of a command (params 5, 6); None: keep current; 'bad': out of range."""
        x, y = cmd.params[4], cmd.params[5]
        if cmd.frame is not None:
            if (x == 0 and y == 0) or x == _INT32_MAX or y == _INT32_MAX:
                return None  # 0/0 or INT32_MAX: stay where you are
            lat, lon = x / 1e7, y / 1e7
        else:
            if not _finite(x, y) or (x == 0.0 and y == 0.0):
                return None
            lat, lon = x, y
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return "bad"
        n, e = self._local(lat, lon)
        if math.hypot(n, e) > MAX_TARGET_DISTANCE_M:
            return "bad"
        return lat, lon

    def _speed_ok(self, v: float) -> bool:
        return 0.0 < v <= self.pm.limits.max_speed_m_s

    def _cmd_reposition(self, cmd: _Cmd) -> _Result:
        speed, z = cmd.params[0], cmd.params[6]
        target = self._target_latlon(cmd)
        if target == "bad":
            return M.MAV_RESULT_DENIED, None
        if (
            _finite(speed)
            and speed not in (-1.0, -2.0)
            and speed != 0.0
            and not self._speed_ok(speed)
        ):
            return M.MAV_RESULT_DENIED, None
        rel = self.pm.target_up_m if self.in_air else self.pm.up_m
        if _finite(z):
            r = self._alt_rel(z, cmd.frame, False)
            if r is None:
                return M.MAV_RESULT_DENIED, None
            rel = r
        if not 0.5 <= rel <= MAX_ALT_M:
            return M.MAV_RESULT_DENIED, None
        if self.hard_failed or not self.in_air:
            return M.MAV_RESULT_FAILED, None
        if isinstance(target, tuple):
            n, e = self._local(*target)
        else:
            n, e = self.pm.target_north_m, self.pm.target_east_m
        self._fly_to(n, e, rel)
        if _finite(speed) and speed > 0.0:
            self.pm.set_speed(speed)
        self._set_behaviour(Behaviour.GUIDED)
        return M.MAV_RESULT_ACCEPTED, None

    def _fly_to(self, n: float, e: float, rel: float) -> None:
        if self.phase in (Phase.LANDING, Phase.TAKEOFF):
            self.phase = Phase.AIRBORNE
        self.pm.hold_vertical = False
        self.land_target = None
        self._track_start = (self.pm.north_m, self.pm.east_m)
        self.pm.set_target(n, e, rel)

    def _cmd_change_speed(self, cmd: _Cmd) -> _Result:
        kind, speed = cmd.params[0], cmd.params[1]
        if not _finite(kind) or int(kind) not in (0, 1, 2, 3) or kind != int(kind):
            return self._malformed(cmd, f"speed type {kind!r}")
        if not _finite(speed) or speed in (-1.0,):
            return M.MAV_RESULT_ACCEPTED, None  # unchanged
        k = int(kind)
        if speed == -2.0:
            if k in (0, 1):
                self.pm.set_speed(self.params.cruise_m_s())
            else:
                self.pm.vertical_rate_m_s = None
            return M.MAV_RESULT_ACCEPTED, None
        if k in (0, 1):
            if not self._speed_ok(speed):
                return M.MAV_RESULT_DENIED, None
            self.pm.set_speed(speed, airspeed=(k == 0))
        else:
            if not 0.1 <= speed <= 10.0:
                return M.MAV_RESULT_DENIED, None
            lim = self.pm.limits
            self.pm.limits = Limits(
                max_speed_m_s=lim.max_speed_m_s,
                max_accel_m_s2=lim.max_accel_m_s2,
                climb_rate_m_s=speed if k == 2 else lim.climb_rate_m_s,
                descent_rate_m_s=speed if k == 3 else lim.descent_rate_m_s,
                land_rate_m_s=lim.land_rate_m_s,
                land_slow_alt_m=lim.land_slow_alt_m,
                max_vert_accel_m_s2=lim.max_vert_accel_m_s2,
            )
        return M.MAV_RESULT_ACCEPTED, None

    def _cmd_land(self, cmd: _Cmd) -> _Result:
        target = self._target_latlon(cmd)
        if target == "bad":
            return M.MAV_RESULT_DENIED, None
        if self.hard_failed:
            return M.MAV_RESULT_FAILED, None
        if not self.in_air:
            return M.MAV_RESULT_ACCEPTED, None
        self._set_behaviour(Behaviour.LAND)
        self._start_landing(self._local(*target) if isinstance(target, tuple) else None)
        return M.MAV_RESULT_ACCEPTED, None

    def _cmd_rtl(self, cmd: _Cmd) -> _Result:
        if self.hard_failed or not self.in_air:
            return M.MAV_RESULT_FAILED, None
        self._set_behaviour(Behaviour.RTL)
        self._enter(Behaviour.RTL)
        return M.MAV_RESULT_ACCEPTED, None

    def _cmd_request_message(self, cmd: _Cmd) -> _Result:
        mid = cmd.params[0]
        if not _finite(mid) or int(mid) not in self._producers:
            return M.MAV_RESULT_DENIED, None
        msg_id = int(mid)

        def send() -> None:
            self._send_message(msg_id)

        return M.MAV_RESULT_ACCEPTED, send

    def _cmd_capabilities(self, cmd: _Cmd) -> _Result:
        return M.MAV_RESULT_ACCEPTED, self._autopilot_version

    def _cmd_get_home(self, cmd: _Cmd) -> _Result:
        return M.MAV_RESULT_ACCEPTED, self._home_position

    def _cmd_message_interval(self, cmd: _Cmd) -> _Result:
        mid_f, us = cmd.params[0], cmd.params[1]
        if not _finite(mid_f, us):
            return self._malformed(cmd, "interval params")
        mid = int(mid_f)
        if mid not in self._producers:
            return M.MAV_RESULT_DENIED, None
        if us == -1.0:
            self._intervals[mid] = 0.0
            self._next_due.pop(mid, None)
            return M.MAV_RESULT_ACCEPTED, None
        if us == 0.0:
            iv = DEFAULT_INTERVALS_S.get(mid, 0.0)
        elif 1.0 <= us <= 100e6:
            iv = max(PHYSICS_DT_S, us / 1e6)
        else:
            return M.MAV_RESULT_DENIED, None
        self._intervals[mid] = iv
        if iv > 0.0:
            self._next_due[mid] = self._t + iv
            self._min_due = min(self._min_due, self._t + iv)
        else:
            self._next_due.pop(mid, None)
        return M.MAV_RESULT_ACCEPTED, None

    def _cmd_inject_failure(self, cmd: _Cmd) -> _Result:
        unit_f, kind_f = cmd.params[0], cmd.params[1]
        if not _finite(unit_f, kind_f):
            return self._malformed(cmd, "failure params")
        unit, kind = int(unit_f), int(kind_f)
        if unit not in INJECTED_MULTIPLIER:
            return M.MAV_RESULT_UNSUPPORTED, None
        if kind == M.FAILURE_TYPE_OK:
            if self.soft is not None and self.soft_source == "inject":
                self.soft = None
                self.multiplier = 1.0
            return M.MAV_RESULT_ACCEPTED, None
        if kind == M.FAILURE_TYPE_OFF:
            if unit == M.FAILURE_UNIT_SYSTEM_BATTERY:
                self.battery.energy_j = 0.0
            self._hard_failure(
                "battery off" if unit == M.FAILURE_UNIT_SYSTEM_BATTERY else "motor off"
            )
            return M.MAV_RESULT_ACCEPTED, None
        if kind in (
            M.FAILURE_TYPE_STUCK,
            M.FAILURE_TYPE_GARBAGE,
            M.FAILURE_TYPE_WRONG,
            M.FAILURE_TYPE_SLOW,
            M.FAILURE_TYPE_DELAYED,
            M.FAILURE_TYPE_INTERMITTENT,
        ):
            if self.soft is None:
                self._begin_soft_failure(
                    SoftFailureSpec(at_s=self._t, multiplier=INJECTED_MULTIPLIER[unit]), "inject"
                )
            return M.MAV_RESULT_ACCEPTED, None
        return M.MAV_RESULT_UNSUPPORTED, None

    def _cmd_mission_start(self, cmd: _Cmd) -> _Result:
        if not self.mission.items or self.hard_failed or not self.armed:
            return M.MAV_RESULT_FAILED, None
        self._set_behaviour(Behaviour.MISSION)
        first = cmd.params[0]
        if _finite(first) and 0 < first < len(self.mission.items):
            self.mission.current = int(first)
        else:
            self.mission.current = 0
        self._start_mission()
        return M.MAV_RESULT_ACCEPTED, None

    _commands: ClassVar[dict[int, Callable[[Vehicle, _Cmd], _Result]]] = {
        M.MAV_CMD_COMPONENT_ARM_DISARM: _cmd_arm,
        M.MAV_CMD_DO_SET_MODE: _cmd_set_mode,
        M.MAV_CMD_NAV_TAKEOFF: _cmd_takeoff,
        M.MAV_CMD_DO_REPOSITION: _cmd_reposition,
        M.MAV_CMD_DO_CHANGE_SPEED: _cmd_change_speed,
        M.MAV_CMD_NAV_LAND: _cmd_land,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _cmd_rtl,
        M.MAV_CMD_REQUEST_MESSAGE: _cmd_request_message,
        M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _cmd_capabilities,
        M.MAV_CMD_GET_HOME_POSITION: _cmd_get_home,
        M.MAV_CMD_SET_MESSAGE_INTERVAL: _cmd_message_interval,
        M.MAV_CMD_INJECT_FAILURE: _cmd_inject_failure,
        M.MAV_CMD_MISSION_START: _cmd_mission_start,
    }

    # === other messages =========================================================================

    def _on_position_target(self, m: Any) -> None:
        if m.type_mask & 0b111:
            return  # position ignored: velocity/acceleration targets are not supported
        lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or not _finite(m.alt):
            self._count("malformed", "position target out of range")
            return
        rel = self._alt_rel(m.alt, m.coordinate_frame, False)
        if rel is None or not 0.5 <= rel <= MAX_ALT_M:
            self._count("malformed", f"position target altitude/frame {m.alt}/{m.coordinate_frame}")
            return
        if not self.in_air or self.hard_failed:
            return
        n, e = self._local(lat, lon)
        if math.hypot(n, e) > MAX_TARGET_DISTANCE_M:
            self._count("malformed", "position target too far")
            return
        self._fly_to(n, e, rel)
        if self.behaviour is not Behaviour.GUIDED:
            self._set_behaviour(Behaviour.GUIDED)

    def _on_timesync(self, m: Any) -> None:
        if m.tc1 == 0:
            self._emit(M.MAVLink_timesync_message(self._unix_us() * 1000, m.ts1))

    def _param_value(self, name: str) -> None:
        i = self.params.index(name)
        assert i is not None
        self._emit(
            M.MAVLink_param_value_message(
                name.encode("ascii"),
                self.params.get(name),
                M.MAV_PARAM_TYPE_REAL32,
                len(self.params),
                i,
            )
        )

    def _on_param_request_list(self, m: Any) -> None:
        for spec in self.params.specs:
            self._param_value(spec.name)

    @staticmethod
    def _param_name(raw: Any) -> str:
        if isinstance(raw, bytes):
            return raw.decode("ascii", "replace").rstrip("\x00")
        return str(raw).rstrip("\x00")

    def _on_param_request_read(self, m: Any) -> None:
        name: str | None
        name = (
            self.params.name_at(m.param_index)
            if m.param_index >= 0
            else self._param_name(m.param_id)
        )
        if name is None or self.params.index(name) is None:
            self._count("malformed", f"unknown parameter {m.param_id!r}/{m.param_index}")
            return
        self._param_value(name)

    def _on_param_set(self, m: Any) -> None:
        name = self._param_name(m.param_id)
        if self.params.index(name) is None:
            self._count("malformed", f"unknown parameter {name!r}")
            return
        if _finite(m.param_value) and self.params.set(name, float(m.param_value)):
            if name in ("WPNAV_SPEED", "MPC_XY_CRUISE"):
                self.pm.set_speed(self.params.cruise_m_s())
            self._apply_rate_params()
        self._param_value(name)

    # --- mission protocol -----------------------------------------------------------------------

    def _mission_ack(self, peer: tuple[int, int], result: int, mission_type: int = 0) -> None:
        self._emit(M.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    def _on_mission_count(self, m: Any) -> None:
        peer = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", 0)
        if mtype != M.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(peer, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if m.count > 1000:
            self._mission_ack(peer, M.MAV_MISSION_NO_SPACE)
            return
        mi = self.mission
        if m.count == 0:
            mi.items = []
            mi.current = 0
            mi.running = False
            mi.upload_deadline_s = None
            self._mission_ack(peer, M.MAV_MISSION_ACCEPTED)
            return
        mi.upload_count = m.count
        mi.upload_items = []
        mi.upload_peer = peer
        mi.upload_retries = 0
        self._request_item(0)

    def _request_item(self, seq: int) -> None:
        mi = self.mission
        p = mi.upload_peer
        self._emit(
            M.MAVLink_mission_request_int_message(p[0], p[1], seq, M.MAV_MISSION_TYPE_MISSION)
        )
        mi.upload_deadline_s = self._t + self.config.protocol_timeout_s

    def _mission_upload_retry(self) -> None:
        mi = self.mission
        mi.upload_retries += 1
        if mi.upload_retries > 5:
            mi.upload_deadline_s = None
            self._mission_ack(mi.upload_peer, M.MAV_MISSION_OPERATION_CANCELLED)
            return
        self._request_item(len(mi.upload_items))

    def _on_mission_item(self, m: Any) -> None:
        mi = self.mission
        if mi.upload_deadline_s is None or getattr(m, "mission_type", 0) != 0:
            return
        if m.seq != len(mi.upload_items):
            self._request_item(len(mi.upload_items))
            return
        is_int = m.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM_INT
        lat = m.x / 1e7 if is_int else m.x
        lon = m.y / 1e7 if is_int else m.y
        nav = m.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_TAKEOFF)
        result = None
        if nav and m.frame not in _RELATIVE_FRAMES | _AMSL_FRAMES:
            result = M.MAV_MISSION_UNSUPPORTED_FRAME
        elif nav and not (_finite(lat) and -90.0 <= lat <= 90.0):
            result = M.MAV_MISSION_INVALID_PARAM5_X
        elif nav and not (_finite(lon) and -180.0 <= lon <= 180.0):
            result = M.MAV_MISSION_INVALID_PARAM6_Y
        if result is not None:
            mi.upload_deadline_s = None
            self._mission_ack(mi.upload_peer, result)
            return
        mi.upload_items.append(
            M.MAVLink_mission_item_int_message(
                self.sysid, 1, m.seq, m.frame, m.command, 0, m.autocontinue,
                m.param1, m.param2, m.param3, m.param4,
                _clamp_int(lat * 1e7, -900000000, 900000000),
                _clamp_int(lon * 1e7, -1800000000, 1800000000),
                m.z, 0,
            )
        )  # fmt: skip
        mi.upload_retries = 0
        if len(mi.upload_items) < mi.upload_count:
            self._request_item(len(mi.upload_items))
            return
        mi.items = mi.upload_items
        mi.upload_items = []
        mi.upload_deadline_s = None
        mi.current = 0
        mi.running = False
        mi.reached_sent = -1
        self._mission_ack(mi.upload_peer, M.MAV_MISSION_ACCEPTED)

    def _on_mission_request_list(self, m: Any) -> None:
        peer = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", 0)
        count = len(self.mission.items) if mtype == 0 else 0
        self._emit(M.MAVLink_mission_count_message(peer[0], peer[1], count, mtype))

    def _on_mission_request(self, m: Any) -> None:
        peer = (m.get_srcSystem(), m.get_srcComponent())
        items = self.mission.items
        if getattr(m, "mission_type", 0) != 0 or not 0 <= m.seq < len(items):
            self._mission_ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, getattr(m, "mission_type", 0))
            return
        it = items[m.seq]
        self._emit(
            M.MAVLink_mission_item_int_message(
                peer[0], peer[1], it.seq, it.frame, it.command,
                int(m.seq == self.mission.current), it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0,
            )
        )  # fmt: skip

    def _on_mission_clear(self, m: Any) -> None:
        peer = (m.get_srcSystem(), m.get_srcComponent())
        self.mission.items = []
        self.mission.current = 0
        self.mission.running = False
        self._mission_ack(peer, M.MAV_MISSION_ACCEPTED, getattr(m, "mission_type", 0))

    def _on_mission_set_current(self, m: Any) -> None:
        if 0 <= m.seq < len(self.mission.items):
            self.mission.current = m.seq
            self.mission.hold_until_s = None
            self._mission_current()

    def _start_mission(self) -> None:
        mi = self.mission
        if mi.current >= len(mi.items):
            mi.current = 0
        mi.running = True
        mi.hold_until_s = None
        mi.reached_sent = -1
        self._begin_item()

    def _mission_reached(self, seq: int) -> None:
        if self.mission.reached_sent != seq:
            self.mission.reached_sent = seq
            self._emit(M.MAVLink_mission_item_reached_message(seq))

    def _begin_item(self) -> None:
        mi = self.mission
        while mi.current < len(mi.items):
            it = mi.items[mi.current]
            if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
                speed = it.param2
                if _finite(speed) and self._speed_ok(speed) and int(it.param1) in (0, 1):
                    self.pm.set_speed(speed, airspeed=int(it.param1) == 0)
                mi.current += 1
                continue
            if it.command == M.MAV_CMD_NAV_TAKEOFF:
                rel = self._alt_rel(it.z, it.frame, True) or self.params.takeoff_alt_m()
                if not self.in_air:
                    self._takeoff(max(0.5, rel))
                else:
                    self._fly_to(self.pm.north_m, self.pm.east_m, max(0.5, rel))
                return
            if it.command == M.MAV_CMD_NAV_WAYPOINT:
                n, e = self._item_ne(it)
                wp_rel = self._alt_rel(it.z, it.frame, True)
                self._fly_to(n, e, wp_rel if wp_rel is not None and wp_rel > 0.5 else self.pm.up_m)
                return
            if it.command == M.MAV_CMD_NAV_LAND:
                self._start_landing(self._item_ne(it) if it.x or it.y else None)
                return
            if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.rtl_stage = 0
                return
            self._count("unsupported_command", f"mission item command {it.command}")
            mi.current += 1
        mi.running = False
        if self.in_air:
            self.pm.hold_here()
            if self.autopilot is Autopilot.PX4:
                self._set_behaviour(Behaviour.HOLD)

    def _item_ne(self, it: Any) -> tuple[float, float]:
        if it.x == 0 and it.y == 0:
            return self.pm.north_m, self.pm.east_m
        return self._local(it.x / 1e7, it.y / 1e7)

    def _run_mission(self) -> None:
        mi = self.mission
        if mi.current >= len(mi.items):
            mi.running = False
            return
        it = mi.items[mi.current]
        pm = self.pm
        done = False
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            done = self.phase is Phase.AIRBORNE
        elif it.command == M.MAV_CMD_NAV_WAYPOINT:
            radius = it.param2 if _finite(it.param2) and it.param2 > 0 else 2.0
            d3 = math.hypot(pm.horizontal_distance_m, pm.target_up_m - pm.up_m)
            if d3 <= radius:
                if mi.hold_until_s is None:
                    self._mission_reached(mi.current)
                    hold = it.param1 if _finite(it.param1) and it.param1 > 0 else 0.0
                    mi.hold_until_s = self._t + hold
                done = self._t >= mi.hold_until_s
        elif it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            rtl_alt = self.params.rtl_alt_m()
            if self.rtl_stage == 0:
                pm.set_target(pm.north_m, pm.east_m, max(pm.up_m, rtl_alt))
                if pm.up_m >= rtl_alt - 0.5:
                    self.rtl_stage = 1
            elif self.phase is not Phase.LANDING:
                pm.set_target(0.0, 0.0, max(pm.target_up_m, rtl_alt))
                if pm.horizontal_distance_m < 1.0 and pm.ground_speed_m_s < 0.5:
                    self._start_landing(None)
            return
        else:
            return  # landing: completes at touchdown
        if done:
            if it.command == M.MAV_CMD_NAV_TAKEOFF:
                self._mission_reached(mi.current)
            mi.current += 1
            mi.hold_until_s = None
            self._begin_item()


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


def _ned_to_body(
    v: tuple[float, float, float], roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """Rotate a NED vector into the body frame (ZYX Euler angles)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    x, y, z = v
    # R_bn = R_x(roll)^T R_y(pitch)^T R_z(yaw)^T
    x1 = cy * x + sy * y
    y1 = -sy * x + cy * y
    z1 = z
    x2 = cp * x1 - sp * z1
    z2 = sp * x1 + cp * z1
    y3 = cr * y1 + sr * z2
    z3 = -sr * y1 + cr * z2
    return x2, y3, z3
