"""The fleet reducer: MAVLink frames in, fleet state out. Shared by the monitor and replay.

Pure and sans-IO: :meth:`FleetReducer.apply` takes a :class:`~groundlink.tlog.Frame` and the time
``now_s`` it was seen (wall clock live, the tlog timestamp in replay); :meth:`FleetReducer.snapshot`
returns an immutable :class:`FleetState` for a given ``now_s``. No sockets, no clock reads.

Only the message types the view needs are decoded (HEARTBEAT, SYS_STATUS, BATTERY_STATUS,
VFR_HUD, ATTITUDE, GLOBAL_POSITION_INT, NAMED_VALUE_FLOAT, STATUSTEXT); every frame counts
towards sequence-gap link loss per (system, component).

Companion status (component 191, issue 6) is read from NAMED_VALUE_FLOAT ``TTF``, ``UPTIME``,
``DLS``, ``SLS``, ``SPEED_CMD`` and from STATUSTEXT. Alert rules (see :class:`FleetConfig`):

* ``link_lost``: a vehicle's last heartbeat is older than ``link_lost_after_s`` (3 s);
* ``low_battery``: battery below ``low_battery_pct``;
* ``soft_failure_predicted``: the companion reports a DLS above 0 or a TTF in
  [0, ``predict_horizon_s``] while no failure is confirmed, or a companion STATUSTEXT
  containing "predict" and "fail";
* ``soft_failure_confirmed``: a companion STATUSTEXT containing "soft" + "fail" and one of
  "confirm", "detected", "occurred";
* ``hard_failure``: HEARTBEAT ``system_status`` CRITICAL or EMERGENCY, or a companion STATUSTEXT
  containing "hard fail".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

from groundlink.mavcodec import MESSAGE_IDS, decode_frame
from groundlink.modes import (
    MAV_AUTOPILOT_INVALID,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_TYPE_GCS,
    autopilot_name,
    mode_name,
    system_status_name,
    vehicle_type_name,
)
from groundlink.tlog import Frame

COMPANION_COMPID: Final = 191
MAV_STATE_CRITICAL: Final = 5
MAV_STATE_EMERGENCY: Final = 6
_UINT16_MAX: Final = 0xFFFF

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


class _Companion:
    __slots__ = ("dls", "last_s", "last_text", "sls", "speed_cmd", "ttf", "uptime")

    def __init__(self) -> None:
        self.ttf: float | None = None
        self.uptime: float | None = None
        self.dls: float | None = None
        self.sls: float | None = None
        self.speed_cmd: float | None = None
        self.last_text: str | None = None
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
        "groundspeed",
        "hard_text",
        "hb_any_s",
        "hb_s",
        "is_gcs",
        "lat",
        "lon",
        "messages",
        "mode",
        "modes_seen",
        "pitch",
        "roll",
        "soft_confirmed",
        "soft_predicted_text",
        "system_status",
        "type",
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
        self.soft_predicted_text = False
        self.hard_text = False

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
        ids = MESSAGE_IDS
        self._handlers: dict[int, Callable[[_System, Any, int, float], None]] = {
            ids["HEARTBEAT"]: self._heartbeat,
            ids["SYS_STATUS"]: self._sys_status,
            ids["BATTERY_STATUS"]: self._battery_status,
            ids["VFR_HUD"]: self._vfr_hud,
            ids["ATTITUDE"]: self._attitude,
            ids["GLOBAL_POSITION_INT"]: self._global_position,
            ids["NAMED_VALUE_FLOAT"]: self._named_value_float,
            ids["STATUSTEXT"]: self._statustext,
        }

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
        s.type = msg.type
        s.autopilot = msg.autopilot
        s.hb_s = now_s
        mode = mode_name(msg.autopilot, msg.type, msg.base_mode, msg.custom_mode)
        s.mode = mode
        s.modes_seen[mode] = None
        s.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        s.system_status = msg.system_status

    def _sys_status(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid == self.config.companion_compid:
            return
        pct = float(msg.battery_remaining) if msg.battery_remaining >= 0 else None
        volts = msg.voltage_battery / 1000.0 if msg.voltage_battery != _UINT16_MAX else None
        amps = msg.current_battery / 100.0 if msg.current_battery >= 0 else None
        if volts is not None and volts <= 0:
            volts = None
        s.set_battery(pct, volts, amps)

    def _battery_status(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if msg.id != 0:
            return
        pct = float(msg.battery_remaining) if msg.battery_remaining >= 0 else None
        cells = [v for v in msg.voltages if v != _UINT16_MAX]
        volts = sum(cells) / 1000.0 if cells else None
        if volts is not None and volts <= 0:
            volts = None
        amps = msg.current_battery / 100.0 if msg.current_battery >= 0 else None
        s.set_battery(pct, volts, amps)

    def _vfr_hud(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        s.airspeed = float(msg.airspeed)
        s.groundspeed = float(msg.groundspeed)
        s.alt_vfr = float(msg.alt)

    def _attitude(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        s.roll = _deg(msg.roll)
        s.pitch = _deg(msg.pitch)
        s.yaw = _deg(msg.yaw)

    def _global_position(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        s.alt_rel = msg.relative_alt / 1000.0
        if msg.lat != 0 or msg.lon != 0:
            s.lat = msg.lat / 1e7
            s.lon = msg.lon / 1e7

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
        if name == "TTF":
            comp.ttf = value_or_none
        elif name == "UPTIME":
            comp.uptime = value_or_none
        elif name == "DLS":
            comp.dls = value_or_none
        elif name == "SLS":
            comp.sls = value_or_none
        elif name == "SPEED_CMD":
            comp.speed_cmd = value_or_none

    def _statustext(self, s: _System, msg: Any, compid: int, now_s: float) -> None:
        if compid != self.config.companion_compid:
            return
        comp = self._companion(s, now_s)
        text = str(msg.text)
        comp.last_text = text
        low = text.lower()
        if "hard fail" in low:
            s.hard_text = True
        elif (
            "soft" in low
            and "fail" in low
            and any(w in low for w in ("confirm", "detected", "occurred"))
        ):
            s.soft_confirmed = True
        elif "predict" in low and "fail" in low:
            s.soft_predicted_text = True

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
                )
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
            now_s=now_s, systems=tuple(systems), summary=summary, alerts=tuple(alerts)
        )

    def _alerts(self, s: _System, state: SystemState) -> list[Alert]:
        cfg = self.config
        out: list[Alert] = []
        sid = state.sysid
        if s.hard_text or (
            s.system_status is not None
            and s.system_status in (MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY)
        ):
            out.append(Alert(sid, "hard_failure", state.system_status or "companion report"))
        comp = state.companion
        if s.soft_confirmed:
            out.append(Alert(sid, "soft_failure_confirmed", comp.last_text or "" if comp else ""))
        elif s.soft_predicted_text or (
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
