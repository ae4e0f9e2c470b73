"""The vehicle's envelope as one companion learns it on link-up (sans-IO): :class:`VehicleLimits`.

On link-up, once a HEARTBEAT has named the autopilot (:class:`~companion.app.autopilot.
AutopilotIdentity`), it reads the parameters of :data:`companion.core.autopilot_limits.PARAMS`
with the parameter protocol (:class:`~companion.link.params.ParamClient`: typed, retried); with
``swarm.vehicle_limits = "set"`` it then raises the speed limit (WPNAV_SPEED / MPC_XY_VEL_MAX)
to the top of the planned speed band within the parameter's documented maximum and reads it
back; the pack voltage comes from SYS_STATUS (or BATTERY_STATUS). The result is this drone's
:class:`~companion.core.envelope.Envelope` (:attr:`VehicleLimits.envelope`), sent to the leader
in every status; one log line says what was read (:attr:`VehicleLimits.log`).

With ``swarm.envelope = "config"`` nothing is read: the envelope is the operator's (the pinned
profile's speed band, not bounding anything beyond it). An autopilot that is neither ArduPilot
nor PX4, or parameters that never come, leave an envelope with what was read (possibly
nothing: the profile then plans alone) — the companion never waits for ever.

Examples
--------
>>> vl = VehicleLimits(mode="vehicle", limits="read", planned_max_m_s=33.3)
>>> vl.settled, vl.envelope is None
(False, True)
>>> VehicleLimits(mode="config", limits="read", planned_max_m_s=33.3).settled
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from companion.core.autopilot_limits import (
    ARDUPILOT,
    PARAMS,
    PX4,
    SPEED_LIMIT,
    envelope_from_params,
    speed_limit_setting,
)
from companion.core.envelope import Envelope
from companion.link.params import ParamClient, ParamFailed, ParamReceived, ParamSetDone
from companion.mavlink import decode

MAV_AUTOPILOT_ARDUPILOTMEGA: Final = 3
MAV_AUTOPILOT_PX4: Final = 12
VOLTAGE_WAIT_S: Final = 5.0
"""After the parameters, how long to wait for a pack voltage before settling without one."""
ENVELOPE_MODES: Final = ("vehicle", "config")
VEHICLE_LIMITS: Final = ("read", "set")


def autopilot_name(mav_autopilot: int | None) -> str | None:
    """``ArduPilot``/``PX4`` for their MAV_AUTOPILOT, else ``None``.

    Examples
    --------
    >>> autopilot_name(3), autopilot_name(12), autopilot_name(0)
    ('ArduPilot', 'PX4', None)
    """
    if mav_autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT
    if mav_autopilot == MAV_AUTOPILOT_PX4:
        return PX4
    return None


@dataclass
class VehicleLimits:
    """Reads (and with ``limits="set"`` raises) one vehicle's envelope; see the module notes."""

    mode: str
    limits: str
    planned_max_m_s: float
    """Top of the speed band the drone's profile plans with (what ``"set"`` asks for)."""
    envelope: Envelope | None = None
    settled: bool = False
    log: list[str] = field(default_factory=list)
    """Lines for the companion's log (taken by the core)."""
    pack_voltage_v: float | None = None
    client: ParamClient | None = None
    _autopilot: str | None = None
    _params_done_s: float | None = None
    _set_out: bool = False
    _missing: list[str] = field(default_factory=list)
    _set_note: str = ""

    def __post_init__(self) -> None:
        if self.mode not in ENVELOPE_MODES:
            raise ValueError(f"envelope mode must be one of {ENVELOPE_MODES}, got {self.mode!r}")
        if self.limits not in VEHICLE_LIMITS:
            raise ValueError(f"vehicle_limits must be one of {VEHICLE_LIMITS}, got {self.limits!r}")
        if self.mode == "config":
            self.envelope = Envelope(source="config (swarm.profile)")
            self.settled = True

    # ------------------------------------------------------------------ input
    def link_up(self) -> None:
        """The link (re)started: read again unless settled (a settled envelope is kept)."""
        if not self.settled:
            self.client = None

    def on_message(self, m: Any, sysid: int, compid: int, now_s: float) -> None:
        """Fold one vehicle message: PARAM_VALUE for the client, the pack voltage."""
        t = m.get_type()
        if compid == 1 and t == "SYS_STATUS":
            v = decode.sys_status(m).battery.voltage_v
            if v is not None and v > 0.0:
                self.pack_voltage_v = v
        elif compid == 1 and t == "BATTERY_STATUS" and self.pack_voltage_v is None:
            v = decode.battery_status(m).battery.voltage_v
            if v is not None and v > 0.0:
                self.pack_voltage_v = v
        elif t == "PARAM_VALUE" and self.client is not None:
            for ev in self.client.on_message(m, sysid, compid, now_s):
                self._on_event(ev, now_s)

    def poll(self, now_s: float, mav_autopilot: int | None, vehicle_sysid: int) -> list[Any]:
        """Start, retry and finish; the PARAM_* messages to send now."""
        if self.settled or self.mode != "vehicle":
            return []
        if self.client is None:
            if mav_autopilot is None:
                return []  # no HEARTBEAT yet
            name = autopilot_name(mav_autopilot)
            if name is None:
                self._settle(f"autopilot {mav_autopilot} has no known limits parameters")
                return []
            self._autopilot = name
            self.client = ParamClient(vehicle_sysid, 1, bytewise=name == PX4)
            self.client.read(PARAMS[name], now_s)
        else:
            for ev in self.client.poll(now_s):
                self._on_event(ev, now_s)
        if not self.client.busy and self._params_done_s is None:
            self._params_done_s = now_s
            self._maybe_set(now_s)
        if (
            not self.client.busy
            and self._params_done_s is not None
            and (self.pack_voltage_v is not None or now_s - self._params_done_s >= VOLTAGE_WAIT_S)
        ):
            self._settle()
        return self.client.take_outgoing()

    # ------------------------------------------------------------------ steps
    def _on_event(self, ev: ParamReceived | ParamSetDone | ParamFailed, now_s: float) -> None:
        if isinstance(ev, ParamFailed):
            if ev.setting is None:
                self._missing.append(ev.name)
            else:
                self._set_note = f"; setting {ev.name} {ev.setting:g} failed: {ev.reason}"
        elif isinstance(ev, ParamSetDone):
            verb = "raised" if ev.accepted else "could not raise"
            self._set_note = f"; {verb} {ev.name} to {ev.requested:g} (reads back {ev.value:g})"

    def _maybe_set(self, now_s: float) -> None:
        if self.limits != "set" or self._autopilot is None or self.client is None:
            return
        want = speed_limit_setting(self._autopilot, self.planned_max_m_s)
        if want is None or self._set_out:
            return
        name, value = want
        have = self.client.values.get(name)
        if have is not None and have >= value:
            return
        self._set_out = True
        self.client.set(name, value, now_s)
        self._params_done_s = None  # wait for the read-back

    def _settle(self, why: str = "") -> None:
        values = {} if self.client is None else dict(self.client.values)
        env = (
            Envelope(source=why)
            if self._autopilot is None
            else envelope_from_params(self._autopilot, values, self.pack_voltage_v)
        )
        self.envelope = env
        self.settled = True
        missing = f"; missing: {', '.join(self._missing)}" if self._missing else ""
        shown = env.describe() if env.known else "nothing bounding"
        self.log.append(f"vehicle envelope: {shown}{missing}{self._set_note}{_why(why)}")

    def take_log(self) -> list[str]:
        """The log lines not yet taken."""
        out, self.log = self.log, []
        return out


def _why(why: str) -> str:
    return f" ({why})" if why and why not in ("",) else ""


__all__ = [
    "ENVELOPE_MODES",
    "SPEED_LIMIT",
    "VEHICLE_LIMITS",
    "VehicleLimits",
    "autopilot_name",
]
