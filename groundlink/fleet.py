"""The fleet reducer: MAVLink frames in, fleet state out. Shared by the monitor and replay.

Pure and sans-IO: :meth:`FleetReducer.apply` takes a :class:`~groundlink.tlog.Frame` and the time
``now_s`` it was seen (wall clock live, the tlog timestamp in replay); :meth:`FleetReducer.snapshot`
returns an immutable :class:`FleetState` for a given ``now_s``. No sockets, no clock reads.

Only the message types the view needs are decoded (HEARTBEAT, SYS_STATUS, BATTERY_STATUS,
GPS_RAW_INT, EKF_STATUS_REPORT, VFR_HUD, ATTITUDE, GLOBAL_POSITION_INT, NAMED_VALUE_FLOAT,
NAMED_VALUE_INT, STATUSTEXT); every frame counts towards sequence-gap link loss per
(system, component).

Battery current follows the MAVLink spec: ``current_battery`` -1 is "not measured"; any other
negative value is a charging current (shown negative).

Health (as MAVProxy's console and QGroundControl show it): sensors present and enabled but not
healthy in SYS_STATUS, ArduPilot's EKF_STATUS_REPORT (flags and variances) and the last
``PreArm:`` STATUSTEXT while disarmed.

Companion status (component 191) is read from the NAMED_VALUE_FLOAT keys of
:mod:`companion.mavlink.names` (prediction, severity, commanded speed, mission progress, OOD
distance) and its events from NAMED_VALUE_INT ``EVENT`` (:class:`~companion.mavlink.names.Event`).
STATUSTEXTs (of every component) only go to the message log (:attr:`FleetState.log`).
Alert rules (see :class:`FleetConfig`):

* ``link_lost``: a vehicle's last heartbeat is older than ``link_lost_after_s`` (3 s);
* ``low_battery``: battery below ``low_battery_pct``;
* ``soft_failure_predicted``: the companion reports a DLS above 0 or a TTF in
  [0, ``predict_horizon_s``] while no failure is confirmed, or its last prediction event is
  ``SOFT_FAILURE_PREDICTED`` (not withdrawn since);
* ``soft_failure_confirmed``: the companion's event ``SOFT_FAILURE_CONFIRMED``;
* ``hard_failure``: HEARTBEAT ``system_status`` CRITICAL or EMERGENCY, or the companion's event
  ``HARD_FAILURE``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

from companion.mavlink import decode
from companion.mavlink import names as gn
from companion.mavlink.dialect import MESSAGE_IDS, decode_frame
from companion.mavlink.modes import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    autopilot_name,
    system_status_name,
    vehicle_type_name,
)
from groundlink.tlog import Frame

COMPANION_COMPID: Final = gn.COMPANION_COMPID
MAV_STATE_CRITICAL: Final = 5
MAV_STATE_EMERGENCY: Final = 6
LOG_KEEP: Final = 500
"""Message-log entries kept (oldest dropped first)."""
EKF_VARIANCE_BAD: Final = 0.8
"""An EKF variance at or above this is unhealthy (MAVProxy's console turns EKF red at 0.8)."""
_EKF_NEEDED: Final = 1 | 2 | 16  # attitude, horizontal velocity, absolute horizontal position
_EKF_BAD_FLAGS: Final = 128 | 1024 | 32768  # constant position mode, uninitialised, GPS glitch

GPS_FIX_NAMES: Final = {
    0: "noGPS", 1: "noFix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTKfl", 6: "RTK", 7: "static",
    8: "PPP",
}  # fmt: skip
"""GPS_FIX_TYPE values in short words (as MAVProxy's console abbreviates them)."""

SENSOR_NAMES: Final = {
    1: "GYRO", 2: "ACCEL", 4: "MAG", 8: "BARO", 16: "ASPD", 32: "GPS", 64: "FLOW", 128: "VISION",
    256: "LASER", 512: "GT", 1024: "RATE", 2048: "ATT", 4096: "YAW", 8192: "ALT", 16384: "XY",
    32768: "MOTORS", 65536: "RC", 131072: "GYRO2", 262144: "ACCEL2", 524288: "MAG2",
    1048576: "FENCE", 2097152: "AHRS", 4194304: "TERRAIN", 8388608: "REVMOTOR",
    16777216: "LOG", 33554432: "BATT", 67108864: "PROX", 134217728: "SATCOM",
    268435456: "PREARM", 536870912: "AVOID", 1073741824: "PROP",
}  # fmt: skip
"""MAV_SYS_STATUS_SENSOR bits in short words."""

ALERT_KINDS: Final = (
    "hard_failure",
    "soft_failure_confirmed",
    "soft_failure_predicted",
    "link_lost",
    "low_battery",
)


@dataclass(frozen=True)
class FleetConfig:
    """Alert thresholds."""

    link_lost_after_s: float = 3.0
    low_battery_pct: float = 20.0
    predict_horizon_s: float = 600.0
    """A reported TTF at or below this (and not negative) counts as a predicted failure."""
    companion_compid: int = COMPANION_COMPID


@dataclass(frozen=True)
class CompanionStatus:
    """What a drone's companion (component 191) last reported."""

    ttf_s: float | None
    uptime_s: float | None
    dls: float | None
    sls: float | None
    speed_cmd_m_s: float | None
    last_text: str | None
    age_s: float
    """Seconds since the last companion message."""
    ood_z: float | None = None
    """Distance of the telemetry from the predictor's training data (RMS z-score)."""
    leg: int | None = None
    legs: int | None = None
    next_node: int | None = None
    node_dist_m: float | None = None
    mission_s: float | None = None
    """The mission clock as the companion last reported it (seconds since mission time 0)."""
    eta_s: float | None = None
    """Planned arrival at the destination, mission clock."""
    leg_eta_s: float | None = None
    """Planned arrival at the current leg's end node, mission clock."""
    window_start_s: float | None = None
    window_end_s: float | None = None
    last_event: str | None = None
    """The label of the last companion event (:class:`~companion.mavlink.names.Event`)."""
    delivered: bool = False

    @property
    def out_of_domain(self) -> bool:
        """The prediction is from telemetry outside the model's training data."""
        return self.ood_z is not None and self.ood_z > gn.OOD_WARN_Z

    @property
    def eta_vs_window(self) -> str | None:
        """``early``, ``on time`` or ``late``: the planned arrival against the window."""
        if self.eta_s is None or self.window_start_s is None or self.window_end_s is None:
            return None
        if self.eta_s < self.window_start_s:
            return "early"
        return "on time" if self.eta_s <= self.window_end_s else "late"


@dataclass(frozen=True)
class Health:
    """Pre-arm and sensor health of one vehicle."""

    unhealthy: tuple[str, ...]
    """Sensors present and enabled but reported unhealthy (SYS_STATUS), e.g. ``("GPS",)``."""
    ekf_ok: bool | None
    """ArduPilot's EKF_STATUS_REPORT: flags and variances good (``None``: not reported)."""
    ekf_detail: str
    prearm_text: str | None
    """The last ``PreArm:`` STATUSTEXT while disarmed (cleared on arming)."""

    @property
    def ok(self) -> bool:
        """Nothing unhealthy reported."""
        return not self.unhealthy and self.ekf_ok is not False and self.prearm_text is None

    @property
    def short(self) -> str:
        """``OK`` or the problems, e.g. ``GPS EKF PreArm``."""
        if self.ok:
            return "OK"
        parts = list(self.unhealthy)
        if self.ekf_ok is False and "EKF" not in parts:
            parts.append("EKF")
        if self.prearm_text is not None:
            parts.append("PreArm")
        return " ".join(parts)


@dataclass(frozen=True)
class LogEntry:
    """One line of the message log: a STATUSTEXT, a companion event or a ground command."""

    seq: int
    """Increasing number (so a view can append only what is new)."""
    time_s: float
    sysid: int
    compid: int
    severity: int
    """MAV_SEVERITY (0 emergency .. 7 debug)."""
    text: str
    source: str
    """``vehicle``, ``companion`` or ``gcs``."""
    mission_s: float | None = None
    """The swarm's mission clock when the line arrived (the latest ``MISSION_S`` any companion
    reported), ``None`` before the mission clock is known."""


@dataclass(frozen=True)
class Alert:
    """One active alert."""

    sysid: int
    kind: str
    """One of :data:`ALERT_KINDS`."""
    detail: str


@dataclass(frozen=True)
class SystemState:
    """One system as the ground station sees it (``None`` = not reported yet)."""

    sysid: int
    vehicle_type: str | None
    autopilot: str | None
    is_gcs: bool
    mode: str | None
    armed: bool | None
    system_status: str | None
    battery_pct: float | None
    battery_v: float | None
    battery_a: float | None
    airspeed_m_s: float | None
    groundspeed_m_s: float | None
    altitude_m: float | None
    """Relative altitude (GLOBAL_POSITION_INT) when known, else VFR_HUD altitude."""
    lat_deg: float | None
    lon_deg: float | None
    roll_deg: float | None
    pitch_deg: float | None
    yaw_deg: float | None
    link_loss_pct: float
    heartbeat_age_s: float | None
    messages: int
    companion: CompanionStatus | None
    modes_seen: tuple[str, ...]
    battery_start_pct: float | None
    battery_min_pct: float | None
    battery_start_v: float | None
    battery_min_v: float | None
    gps_fix: str | None = None
    """GPS fix type in short words (``3D``, ``RTK``, ``noFix``)."""
    gps_sats: int | None = None
    health: Health | None = None
    last_text: str | None = None
    """The autopilot's own last STATUSTEXT."""


@dataclass(frozen=True)
class SwarmSummary:
    """One line about the whole swarm (ground stations excluded)."""

    vehicles: int
    armed: int
    link_lost: int
    failing: int
    """Vehicles with a predicted or confirmed soft failure or a hard failure."""
    mean_battery_pct: float | None
    min_battery_pct: float | None
    max_sls: float | None
    messages: int


@dataclass(frozen=True)
class FleetState:
    """The whole picture at ``now_s``."""

    now_s: float
    systems: tuple[SystemState, ...]
    summary: SwarmSummary
    alerts: tuple[Alert, ...]
    log: tuple[LogEntry, ...] = ()
    """The message log, oldest first (at most :data:`LOG_KEEP`)."""


_FLOAT_KEYS: Final = {
    gn.KEY_TTF: "ttf",
    gn.KEY_UPTIME: "uptime",
    gn.KEY_DLS: "dls",
    gn.KEY_SLS: "sls",
    gn.KEY_SPEED_CMD: "speed_cmd",
    gn.KEY_OOD: "ood",
    gn.KEY_LEG: "leg",
    gn.KEY_LEGS: "legs",
    gn.KEY_NEXT_NODE: "next_node",
    gn.KEY_NODE_DIST: "node_dist",
    gn.KEY_MISSION_S: "mission_s",
    gn.KEY_ETA_S: "eta_s",
    gn.KEY_LEG_ETA_S: "leg_eta_s",
    gn.KEY_WINDOW_START_S: "win_st",
    gn.KEY_WINDOW_END_S: "win_et",
}
"""NAMED_VALUE_FLOAT key -> :class:`_Companion` attribute."""


class _Companion:
    __slots__ = (
        "delivered",
        "dls",
        "eta_s",
        "last_event",
        "last_s",
        "last_text",
        "leg",
        "leg_eta_s",
        "legs",
        "mission_s",
        "next_node",
        "node_dist",
        "ood",
        "ood_warned",
        "sls",
        "speed_cmd",
        "ttf",
        "uptime",
        "win_et",
        "win_st",
    )

    def __init__(self) -> None:
        self.ttf: float | None = None
        self.uptime: float | None = None
        self.dls: float | None = None
        self.sls: float | None = None
        self.speed_cmd: float | None = None
        self.ood: float | None = None
        self.ood_warned = False
        self.leg: float | None = None
        self.legs: float | None = None
        self.next_node: float | None = None
        self.node_dist: float | None = None
        self.mission_s: float | None = None
        self.eta_s: float | None = None
        self.leg_eta_s: float | None = None
        self.win_st: float | None = None
        self.win_et: float | None = None
        self.last_text: str | None = None
        self.last_event: str | None = None
        self.delivered = False
        self.last_s = 0.0


class _System:
    """Mutable per-system accumulator (internal to the reducer)."""

    __slots__ = (
        "airspeed",
        "alt_rel",
        "alt_vfr",
        "armed",
        "autopilot",
        "battery_a",
        "battery_min_pct",
        "battery_min_v",
        "battery_pct",
        "battery_start_pct",
        "battery_start_v",
        "battery_v",
        "companion",
        "ekf_detail",
        "ekf_ok",
        "gps_fix",
        "gps_sats",
        "groundspeed",
        "hard_event",
        "hb_any_s",
        "hb_s",
        "is_gcs",
        "lat",
        "lon",
        "messages",
        "mode",
        "modes_seen",
        "pitch",
        "prearm_text",
        "roll",
        "soft_confirmed",
        "soft_predicted_event",
        "system_status",
        "type",
        "unhealthy",
        "unhealthy_bits",
        "vehicle_text",
        "yaw",
    )

    def __init__(self) -> None:
        self.type: int | None = None
        self.autopilot: int | None = None
        self.is_gcs = False
        self.mode: str | None = None
        self.modes_seen: dict[str, None] = {}
        self.armed: bool | None = None
        self.system_status: int | None = None
        self.battery_pct: float | None = None
        self.battery_v: float | None = None
        self.battery_a: float | None = None
        self.battery_start_pct: float | None = None
        self.battery_min_pct: float | None = None
        self.battery_start_v: float | None = None
        self.battery_min_v: float | None = None
        self.airspeed: float | None = None
        self.groundspeed: float | None = None
        self.alt_vfr: float | None = None
        self.alt_rel: float | None = None
        self.lat: float | None = None
        self.lon: float | None = None
        self.roll: float | None = None
        self.pitch: float | None = None
        self.yaw: float | None = None
        self.hb_s: float | None = None  # last autopilot heartbeat
        self.hb_any_s: float | None = None  # last heartbeat of any component
        self.messages = 0
        self.companion: _Companion | None = None
        self.soft_confirmed = False
        self.soft_predicted_event = False
        self.hard_event = False
        self.gps_fix: int | None = None
        self.gps_sats: int | None = None
        self.unhealthy: tuple[str, ...] = ()
        self.unhealthy_bits = 0
        self.ekf_ok: bool | None = None
        self.ekf_detail = ""
        self.prearm_text: str | None = None
        self.vehicle_text: str | None = None

    def set_battery(self, pct: float | None, volts: float | None, amps: float | None) -> None:
        if pct is not None:
            self.battery_pct = pct
            if self.battery_start_pct is None:
                self.battery_start_pct = pct
            if self.battery_min_pct is None or pct < self.battery_min_pct:
                self.battery_min_pct = pct
        if volts is not None:
            self.battery_v = volts
            if self.battery_start_v is None:
                self.battery_start_v = volts
            if self.battery_min_v is None or volts < self.battery_min_v:
                self.battery_min_v = volts
        if amps is not None:
            self.battery_a = amps


class _Link:
    """Sequence-gap accounting for one (sysid, compid) stream.

    A repeated sequence number is a duplicate (not a loss); a frame up to
    :data:`_REORDER_WINDOW` behind the last one arrived late (it was counted lost, so it is
    taken back); three late frames in a row mean the sender restarted: resynchronise.
    """

    __slots__ = ("duplicates", "last_seq", "late_run", "lost", "received")

    def __init__(self, seq: int) -> None:
        self.last_seq = seq
        self.received = 1
        self.lost = 0
        self.duplicates = 0
        self.late_run = 0

    def update(self, seq: int) -> None:
        if seq == self.last_seq:
            self.duplicates += 1
            return
        gap = (seq - self.last_seq - 1) & 0xFF
        self.received += 1
        if gap >= 256 - _REORDER_WINDOW:
            self.late_run += 1
            if self.late_run >= 3:
                self.last_seq = seq
                self.late_run = 0
            elif self.lost > 0:
                self.lost -= 1
            return
        self.late_run = 0
        self.lost += gap
        self.last_seq = seq


_REORDER_WINDOW: Final = 64


def _deg(rad: float) -> float:
    return math.degrees(rad)


_EVENT_SEVERITY: Final = {
    gn.Event.SOFT_FAILURE_PREDICTED: 4,
    gn.Event.SOFT_FAILURE_CONFIRMED: 3,
    gn.Event.HARD_FAILURE: 2,
    gn.Event.NO_PLAN: 4,
    gn.Event.OUT_OF_DOMAIN: 4,
    gn.Event.NOT_READY: 4,
    gn.Event.VEHICLE_REBOOTED: 4,
    gn.Event.VEHICLE_REPLACED: 3,
    gn.Event.MISSION_ABORTED: 3,
    gn.Event.VEHICLE_SPOOFED: 4,
    gn.Event.SIGNING_MISMATCH: 3,
    gn.Event.DRONE_LOST: 3,
    gn.Event.DELIVERY_PARTIAL: 4,
    gn.Event.FAULT_DETECTED: 3,
    gn.Event.PLAN_NOT_HELD: 4,
}
"""MAV_SEVERITY of each companion event in the log (others: 6, info)."""


def _opt_int(value: float | None) -> int | None:
    return None if value is None else round(value)


class FleetReducer:
    """Fold MAVLink frames into per-system state.

    Parameters
    ----------
    config
        Alert thresholds.
    """

    def __init__(self, config: FleetConfig | None = None) -> None:
        self.config = config or FleetConfig()
        self._systems: dict[int, _System] = {}
        self._links: dict[tuple[int, int], _Link] = {}
        self.frames = 0
        self.decode_errors = 0
        self._log: deque[LogEntry] = deque(maxlen=LOG_KEEP)
        self._log_seq = 0
        self._mission_s: float | None = None
        ids = MESSAGE_IDS
        self._handlers: dict[int, Callable[[_System, Any, int, float], None]] = {
            ids["HEARTBEAT"]: self._heartbeat,
            ids["SYS_STATUS"]: self._sys_status,
            ids["BATTERY_STATUS"]: self._battery_status,
            ids["VFR_HUD"]: self._vfr_hud,
            ids["ATTITUDE"]: self._attitude,
            ids["GLOBAL_POSITION_INT"]: self._global_position,
            ids["NAMED_VALUE_FLOAT"]: self._named_value_float,
            ids["NAMED_VALUE_INT"]: self._named_value_int,
            ids["STATUSTEXT"]: self._statustext,
            ids["GPS_RAW_INT"]: self._gps_raw,
            ids["EKF_STATUS_REPORT"]: self._ekf_status,
        }
        self._companion_only = frozenset((ids["NAMED_VALUE_FLOAT"], ids["NAMED_VALUE_INT"]))
        """Read only from the companion component: other components' are not even decoded."""

    # ------------------------------------------------------------------ input
    def apply(self, frame: Frame, now_s: float) -> None:
        """Fold one valid frame seen at ``now_s`` (seconds) into the state."""
        self.frames += 1
        sysid = frame.sysid
        system = self._systems.get(sysid)
        if system is None:
            system = self._systems[sysid] = _System()
        system.messages += 1
        key = (sysid, frame.compid)
        link = self._links.get(key)
        if link is None:
            self._links[key] = _Link(frame.seq)
        else:
            link.update(frame.seq)
        handler = self._handlers.get(frame.msgid)
        if handler is not None:
            if frame.msgid in self._companion_only and frame.compid != self.config.companion_compid:
                return
            try:
                msg = decode_frame(frame.raw)
            except Exception:  # never let one frame stop the loop
                self.decode_errors += 1
                return
            handler(system, msg, frame.compid, now_s)

    def _heartbeat(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        s.hb_any_s = now_s
        if msg.type == MAV_TYPE_GCS:
            s.is_gcs = True
            s.type = msg.type
            s.autopilot = msg.autopilot
            s.hb_s = now_s
            return
        if msg.autopilot == MAV_AUTOPILOT_INVALID:
            if compid == self.config.companion_compid:
                self._companion(s, now_s)
            if s.type is None:
                s.type = msg.type
                s.autopilot = msg.autopilot
            return
        hb = decode.heartbeat(msg)
        s.type = hb.mav_type
        s.autopilot = hb.autopilot
        s.hb_s = now_s
        s.mode = hb.mode
        s.modes_seen[hb.mode] = None
        s.armed = hb.armed
        if s.armed:
            s.prearm_text = None
        s.system_status = hb.system_status

    def _sys_status(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid == self.config.companion_compid:
            return
        st = decode.sys_status(msg)
        b = st.battery
        s.set_battery(b.remaining_pct, b.voltage_v, b.current_a)
        bad = st.unhealthy_sensors
        if bad != s.unhealthy_bits:  # names only when the set changes (SYS_STATUS is frequent)
            s.unhealthy_bits = bad
            s.unhealthy = tuple(name for bit, name in SENSOR_NAMES.items() if bad & bit)

    def _battery_status(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        bs = decode.battery_status(msg)
        if bs.battery_id != 0:
            return
        b = bs.battery
        s.set_battery(b.remaining_pct, b.voltage_v, b.current_a)

    def _gps_raw(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid == self.config.companion_compid:
            return
        gps = decode.gps_raw(msg)
        s.gps_fix = gps.fix_type
        s.gps_sats = gps.satellites

    def _ekf_status(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        ekf = decode.ekf_status(msg)
        flags = ekf.flags
        variances = {
            "vel": ekf.velocity_variance,
            "pos": ekf.pos_horiz_variance,
            "hgt": ekf.pos_vert_variance,
            "mag": ekf.compass_variance,
        }
        high = [k for k, v in variances.items() if v >= EKF_VARIANCE_BAD]
        missing = (flags & _EKF_NEEDED) != _EKF_NEEDED
        bad_flag = bool(flags & _EKF_BAD_FLAGS)
        s.ekf_ok = not (high or missing or bad_flag)
        detail = [f"{k} variance" for k in high]
        if missing:
            detail.append("no position estimate")
        if flags & 32768:
            detail.append("GPS glitch")
        elif bad_flag:
            detail.append("constant position mode" if flags & 128 else "uninitialised")
        s.ekf_detail = ", ".join(detail)

    def _vfr_hud(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        hud = decode.vfr_hud(msg)
        s.airspeed = hud.airspeed_m_s
        s.groundspeed = hud.groundspeed_m_s
        s.alt_vfr = hud.alt_m

    def _attitude(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        att = decode.attitude(msg)
        s.roll = _deg(att.roll_rad)
        s.pitch = _deg(att.pitch_rad)
        s.yaw = _deg(att.yaw_rad)

    def _global_position(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        pos = decode.global_position(msg)
        s.alt_rel = pos.relative_alt_m
        if pos.has_position:
            s.lat = pos.lat_deg
            s.lon = pos.lon_deg

    def _companion(self, s: _System, now_s: float) -> _Companion:
        comp = s.companion
        if comp is None:
            comp = s.companion = _Companion()
        comp.last_s = now_s
        return comp

    def _named_value_float(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid != self.config.companion_compid:
            return
        comp = self._companion(s, now_s)
        name = str(msg.name).strip().upper()
        value = float(msg.value)
        if not math.isfinite(value):
            value_or_none: float | None = None
        else:
            value_or_none = value
        attr = _FLOAT_KEYS.get(name)
        if attr is not None:
            setattr(comp, attr, value_or_none)
            if name == gn.KEY_MISSION_S and value_or_none is not None:
                self._mission_s = value_or_none
            elif name == gn.KEY_OOD:
                self._ood_log(comp, int(msg.get_srcSystem()), compid, value_or_none, now_s)

    def _ood_log(
        self, comp: _Companion, sysid: int, compid: int, z: float | None, now_s: float
    ) -> None:
        """One log line when a companion's telemetry leaves (or re-enters) the training data."""
        outside = z is not None and z > gn.OOD_WARN_Z
        if outside and not comp.ood_warned and z is not None:
            text = f"prediction outside training data (OOD z {z:.1f} > {gn.OOD_WARN_Z:g})"
            self.add_log(now_s, sysid, compid, 4, text, "companion")
        elif comp.ood_warned and not outside:
            self.add_log(
                now_s, sysid, compid, 6, "prediction back inside training data", "companion"
            )
        comp.ood_warned = outside

    def _named_value_int(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid != self.config.companion_compid:
            return
        name = str(msg.name).rstrip("\x00").strip().upper()
        if name in (gn.KEY_LOST, gn.KEY_REJOINED):  # the leader on another drone (issue 13)
            what = "lost (companion silent)" if name == gn.KEY_LOST else "rejoined"
            sysid = int(msg.get_srcSystem())
            self.add_log(now_s, sysid, compid, 3 if name == gn.KEY_LOST else 6,
                         f"drone {int(msg.value)} {what}", "companion")  # fmt: skip
            return
        if name != gn.KEY_EVENT:
            return
        comp = self._companion(s, now_s)
        sysid = int(msg.get_srcSystem())
        try:
            event = gn.Event(int(msg.value))
        except ValueError:  # a newer companion's event: log it, change nothing
            self.add_log(now_s, sysid, compid, 6, f"event {int(msg.value)}", "companion")
            return
        comp.last_event = event.label
        if event is gn.Event.SOFT_FAILURE_PREDICTED:
            s.soft_predicted_event = True
        elif event is gn.Event.PREDICTION_WITHDRAWN:
            s.soft_predicted_event = False
        elif event is gn.Event.SOFT_FAILURE_CONFIRMED:
            s.soft_confirmed = True
        elif event is gn.Event.HARD_FAILURE:
            s.hard_event = True
        elif event is gn.Event.DELIVERY_COMPLETE:
            comp.delivered = True
        severity = _EVENT_SEVERITY.get(event, 6)
        self.add_log(now_s, sysid, compid, severity, f"event: {event.label}", "companion")

    def _statustext(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        text = str(msg.text).rstrip("\x00").strip()
        companion = compid == self.config.companion_compid
        if companion:
            self._companion(s, now_s).last_text = text
        else:
            s.vehicle_text = text
            if text.lower().startswith("prearm:") and not s.armed:
                s.prearm_text = text
        source = "companion" if companion else "vehicle"
        sysid = int(msg.get_srcSystem())
        self.add_log(now_s, sysid, compid, int(msg.severity), text, source)

    def add_log(
        self, now_s: float, sysid: int, compid: int, severity: int, text: str, source: str
    ) -> None:
        """Append a line to the message log (the monitor logs its own commands here)."""
        self._log_seq += 1
        self._log.append(
            LogEntry(self._log_seq, now_s, sysid, compid, severity, text, source, self._mission_s)
        )

    # ----------------------------------------------------------------- output
    def link_loss_pct(self, sysid: int) -> float:
        """Percentage of frames lost (sequence gaps) over all components of ``sysid``."""
        lost = received = 0
        for (sid, _), link in self._links.items():
            if sid == sysid:
                lost += link.lost
                received += link.received
        total = lost + received
        return 100.0 * lost / total if total else 0.0

    def battery_of(self, sysid: int) -> tuple[float | None, float | None] | None:
        """``(battery %, battery V)`` of vehicle ``sysid`` now (``None``: unknown system or a
        ground station). Cheap: no snapshot is built (replay calls it per battery message)."""
        s = self._systems.get(sysid)
        if s is None or s.is_gcs:
            return None
        return s.battery_pct, s.battery_v

    def system_ids(self) -> tuple[int, ...]:
        """Systems seen so far, sorted."""
        return tuple(sorted(self._systems))

    def snapshot(self, now_s: float) -> FleetState:
        """An immutable view of the fleet at ``now_s``."""
        systems: list[SystemState] = []
        alerts: list[Alert] = []
        for sysid in sorted(self._systems):
            s = self._systems[sysid]
            hb = s.hb_s if s.hb_s is not None else s.hb_any_s
            hb_age = max(0.0, now_s - hb) if hb is not None else None
            comp_state: CompanionStatus | None = None
            c = s.companion
            if c is not None:
                comp_state = CompanionStatus(
                    ttf_s=c.ttf,
                    uptime_s=c.uptime,
                    dls=c.dls,
                    sls=c.sls,
                    speed_cmd_m_s=c.speed_cmd,
                    last_text=c.last_text,
                    age_s=max(0.0, now_s - c.last_s),
                    ood_z=c.ood,
                    leg=_opt_int(c.leg),
                    legs=_opt_int(c.legs),
                    next_node=_opt_int(c.next_node),
                    node_dist_m=c.node_dist,
                    mission_s=c.mission_s,
                    eta_s=c.eta_s,
                    leg_eta_s=c.leg_eta_s,
                    window_start_s=c.win_st,
                    window_end_s=c.win_et,
                    last_event=c.last_event,
                    delivered=c.delivered,
                )
            health: Health | None = None
            if not s.is_gcs and (s.hb_s is not None or s.unhealthy or s.ekf_ok is not None):
                health = Health(s.unhealthy, s.ekf_ok, s.ekf_detail, s.prearm_text)
            state = SystemState(
                sysid=sysid,
                vehicle_type=vehicle_type_name(s.type) if s.type is not None else None,
                autopilot=autopilot_name(s.autopilot) if s.autopilot is not None else None,
                is_gcs=s.is_gcs,
                mode=s.mode,
                armed=s.armed,
                system_status=(
                    system_status_name(s.system_status) if s.system_status is not None else None
                ),
                battery_pct=s.battery_pct,
                battery_v=s.battery_v,
                battery_a=s.battery_a,
                airspeed_m_s=s.airspeed,
                groundspeed_m_s=s.groundspeed,
                altitude_m=s.alt_rel if s.alt_rel is not None else s.alt_vfr,
                lat_deg=s.lat,
                lon_deg=s.lon,
                roll_deg=s.roll,
                pitch_deg=s.pitch,
                yaw_deg=s.yaw,
                link_loss_pct=self.link_loss_pct(sysid),
                heartbeat_age_s=hb_age,
                messages=s.messages,
                companion=comp_state,
                modes_seen=tuple(s.modes_seen),
                battery_start_pct=s.battery_start_pct,
                battery_min_pct=s.battery_min_pct,
                battery_start_v=s.battery_start_v,
                battery_min_v=s.battery_min_v,
                gps_fix=(
                    GPS_FIX_NAMES.get(s.gps_fix, str(s.gps_fix)) if s.gps_fix is not None else None
                ),
                gps_sats=s.gps_sats,
                health=health,
                last_text=s.vehicle_text,
            )
            systems.append(state)
            if not s.is_gcs:
                alerts.extend(self._alerts(s, state))
        vehicles = [x for x in systems if not x.is_gcs]
        batteries = [x.battery_pct for x in vehicles if x.battery_pct is not None]
        sls_values = [
            x.companion.sls for x in vehicles if x.companion is not None and x.companion.sls
        ]
        failing = {
            a.sysid
            for a in alerts
            if a.kind in ("hard_failure", "soft_failure_confirmed", "soft_failure_predicted")
        }
        summary = SwarmSummary(
            vehicles=len(vehicles),
            armed=sum(1 for x in vehicles if x.armed),
            link_lost=sum(1 for a in alerts if a.kind == "link_lost"),
            failing=len(failing),
            mean_battery_pct=sum(batteries) / len(batteries) if batteries else None,
            min_battery_pct=min(batteries) if batteries else None,
            max_sls=max(v for v in sls_values if v is not None) if sls_values else None,
            messages=self.frames,
        )
        order = {k: i for i, k in enumerate(ALERT_KINDS)}
        alerts.sort(key=lambda a: (order[a.kind], a.sysid))
        return FleetState(
            now_s=now_s,
            systems=tuple(systems),
            summary=summary,
            alerts=tuple(alerts),
            log=tuple(self._log),
        )

    def _alerts(self, s: _System, state: SystemState) -> list[Alert]:
        cfg = self.config
        out: list[Alert] = []
        sid = state.sysid
        if s.hard_event or (
            s.system_status is not None
            and s.system_status in (MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY)
        ):
            out.append(Alert(sid, "hard_failure", state.system_status or "companion: hard failure"))
        comp = state.companion
        if s.soft_confirmed:
            out.append(Alert(sid, "soft_failure_confirmed", "confirmed by the companion"))
        elif s.soft_predicted_event or (
            comp is not None
            and (
                (comp.dls or 0.0) > 0.0
                or (comp.ttf_s is not None and 0.0 <= comp.ttf_s <= cfg.predict_horizon_s)
            )
        ):
            ttf = comp.ttf_s if comp is not None else None
            detail = f"TTF {ttf:.0f} s" if ttf is not None else ""
            out.append(Alert(sid, "soft_failure_predicted", detail))
        if state.heartbeat_age_s is not None and state.heartbeat_age_s > cfg.link_lost_after_s:
            out.append(Alert(sid, "link_lost", f"no heartbeat for {state.heartbeat_age_s:.1f} s"))
        if state.battery_pct is not None and state.battery_pct < cfg.low_battery_pct:
            out.append(Alert(sid, "low_battery", f"{state.battery_pct:.0f} %"))
        return out
