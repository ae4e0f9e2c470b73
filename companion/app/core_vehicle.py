"""The core's glue to its vehicle watch: readiness, the departure gate, reboots (sans-IO).

:class:`VehicleWatchMixin` is mixed into :class:`~companion.app.core.CompanionCore` (kept
apart so the core stays small); the decisions themselves are pure and live in
:mod:`companion.app.readiness`, :mod:`companion.app.departure`, :mod:`companion.app.reboot`,
:mod:`companion.app.telemetry_watch` and :mod:`companion.app.vehicle_watch`. Here: feeding them
the vehicle's messages, asking for the telemetry they need, telling what they say (log line,
STATUSTEXT, ground-station event), taking a fresh pilot for an interrupted leg, and the
leader's abort of the plan when a drone stopped (docs/companion.md "Readiness and vehicle
changes").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from companion.app.autopilot import AutopilotIdentity
from companion.app.pilot import Pilot, Stage
from companion.app.ports import VehiclePort
from companion.app.protocol import Plan, Status
from companion.app.readiness import readiness_requests
from companion.app.reboot import ChangeKind, VehicleChange, disarmed_in_flight
from companion.app.telemetry_watch import TelemetryWatch
from companion.app.vehicle import VehicleView
from companion.app.vehicle_watch import Notice, VehicleWatch
from companion.config import SwarmConfig
from companion.core.skyway import SkywayNetwork, haversine_m
from companion.link import commands as cmds
from companion.link.codec import MessageReceived
from companion.link.commands import CommandFailed
from companion.link.notices import LinkNotice, VehicleSpoofed
from companion.mavlink.dialect import mavlink2
from companion.mavlink.names import Event

__all__ = ["VehicleWatchMixin"]


class VehicleWatchMixin:
    """Readiness and vehicle-change handling of the companion core (see the module notes)."""

    # provided by CompanionCore
    cfg: SwarmConfig
    drone_id: int
    net: SkywayNetwork
    view: VehicleView
    pilot: Pilot
    autopilot: AutopilotIdentity
    plan: Plan
    statuses: dict[int, Status]
    link: VehiclePort | None
    mono_s: float
    say: Callable[[str], None]
    _last_plan: float

    def _statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        raise NotImplementedError

    def _gcs_event(self, event: Event) -> None:
        raise NotImplementedError

    def _init_vehicle_watch(self) -> None:
        self.vwatch = VehicleWatch(self.drone_id, self.cfg.ready_timeout_s)
        """Readiness (the departure gate) and reboot/replacement of the vehicle."""
        self.telemetry = TelemetryWatch()
        """Requested telemetry that has not arrived (re-requested; given up -> not sent)."""
        self._asked_readiness = False  # EKF_STATUS_REPORT asked of this boot of the autopilot
        self._disarmed_since: float | None = None
        self._resume_wait_s: float | None = None

    def _new_pilot(self) -> Pilot:
        return Pilot(self.net, self.cfg.cruise_alt_m, identity=self.autopilot)

    @property
    def stopped(self) -> str | None:
        """Why the mission stopped for this companion (a readiness timeout, a replaced vehicle,
        the leader's abort); ``None`` while it did not."""
        return self.vwatch.stopped

    def _watch_message(self, ev: MessageReceived) -> None:
        """An autopilot message for the telemetry watch, the readiness check and the identity
        watch; the first heartbeat of each boot asks for the autopilot's readiness telemetry."""
        msg = ev.message
        self.telemetry.on_message(int(msg.get_msgId()))
        ch = self.vwatch.on_message(msg, ev.sysid, ev.at_s)
        if ch is not None:
            self._vehicle_change(ch, ev.at_s)
        if self._asked_readiness or msg.get_type() != "HEARTBEAT" or self.link is None:
            return
        ap = int(msg.autopilot)
        if ap == mavlink2.MAV_AUTOPILOT_INVALID:
            return
        self._asked_readiness = True
        extra = readiness_requests(ap, self.cfg.telemetry_hz)
        for mid, hz in extra:
            self.link.send_command(cmds.set_message_interval(mid, hz))
        self.telemetry.requested(extra, ev.at_s)

    def _take_view_changes(self, now_s: float) -> None:
        """Reboots the vehicle view found in ``time_boot_ms``."""
        while self.view.changes:
            self._vehicle_change(self.view.changes.pop(0), now_s)

    def _stream_refused(self, ev: CommandFailed) -> bool:
        """A refused SET_MESSAGE_INTERVAL: that message is given up (readiness learns it will
        not come); True if ``ev`` was one (no pilot command to re-send)."""
        if ev.spec.command != mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            return False
        if ev.result is not None:
            self.telemetry.on_refused(int(ev.spec.params[0]))
            self.vwatch.readiness.not_sent = set(self.telemetry.given_up)
        return True

    def _telemetry_requested(self, now_s: float, *, recovered: bool = False) -> None:
        """The endpoint has just asked for its telemetry (link up, or back: ``recovered``;
        the autopilot may have restarted meanwhile, so its own requests are sent again)."""
        if recovered:
            self._asked_readiness = False
        if self.link is not None:
            self.telemetry.requested(self.link.endpoint.config.telemetry, now_s)

    def _re_request(self) -> None:
        """Ask again for requested telemetry that did not come; readiness learns what will
        not come."""
        due = self.telemetry.due(self.mono_s)
        if self.link is not None:
            for mid, hz in due:
                self.link.send_command(cmds.set_message_interval(mid, hz))
        self.vwatch.readiness.not_sent = set(self.telemetry.given_up)

    def _link_notice(self, ev: LinkNotice) -> None:
        """A spoofed-vehicle or signing notice of the endpoint: logged; the first of each
        (a new spoofing source, a signing mistake) also as STATUSTEXT and ground event (the
        periodic spoof summaries are only logged)."""
        self.say(f"drone {self.drone_id}: {ev.line}")
        if isinstance(ev, VehicleSpoofed):
            if ev.first:
                self._statustext(f"D{self.drone_id} spoofed vehicle from {ev.source}"[:50], 4)
                self._gcs_event(Event.VEHICLE_SPOOFED)
            return
        self._statustext(f"D{self.drone_id} signing: {ev.issue.value}"[:50], 3)
        self._gcs_event(Event.SIGNING_MISMATCH)

    def _tell(self, notices: list[Notice]) -> None:
        for n in notices:
            self.say(n.line)
            self._statustext(n.text[:50], n.severity)
            self._gcs_event(n.event)

    def _vehicle_change(self, ch: VehicleChange, now_s: float) -> None:
        """A reboot or replacement: told, recorded; the interrupted leg (if any) is flown again
        by a fresh pilot once the vehicle is ready (:mod:`companion.app.vehicle_watch`)."""
        if ch.vehicle_s is None:
            ch = replace(ch, vehicle_s=self.view.vehicle_s)
        busy = self.pilot.busy
        self._tell(self.vwatch.on_change(ch, now_s, busy))
        if ch.kind in (ChangeKind.REBOOTED, ChangeKind.AUTOPILOT_CHANGED):
            self._asked_readiness = False  # the restarted autopilot forgot every interval
            self.telemetry.restart()
            self.autopilot.link_up()  # ask the restarted autopilot who it is again
            if self.link is not None:
                self.link.endpoint.request_telemetry(now_s)
                self._telemetry_requested(now_s)
        if busy and self.vwatch.stopped is None:
            old = self.pilot
            waited = 0.0
            if old.leg_start_vehicle_s is not None and self.view.vehicle_s is not None:
                waited = self.view.vehicle_s - old.leg_start_vehicle_s
            left = old.leg.wait_before_s - waited if old.leg is not None else 0.0
            self._resume_wait_s = max(0.0, left) if old.stage is Stage.WAIT else 0.0
            self.pilot = self._new_pilot()
            self.pilot.hops = old.hops

    def _check_disarmed(self) -> None:
        """Disarmed on the ground while the pilot cruises (for a vehicle second) or lands away
        from the pad (at once): a :class:`ChangeKind.DISARMED_IN_FLIGHT`."""
        v, pl = self.view, self.pilot
        if pl.leg is None or v.vehicle_s is None or v.lat_deg is None or v.lon_deg is None:
            self._disarmed_since = None
            return
        end = self.net.node(pl.leg.path[-1])
        dist = haversine_m(v.lat_deg, v.lon_deg, end.lat_deg, end.lon_deg)
        cruise, land = pl.stage is Stage.CRUISE, pl.stage is Stage.LAND
        if not disarmed_in_flight(cruise, land, v.armed, v.on_ground, dist):
            self._disarmed_since = None
            return
        if self._disarmed_since is None:
            self._disarmed_since = v.vehicle_s
        # landing away from the pad: at once (the pilot would take the touchdown as landed)
        if land or v.vehicle_s - self._disarmed_since >= 1.0:
            self._disarmed_since = None
            detail = (
                f"disarmed on the ground {dist:.0f} m from node {end.node_id} while the pilot "
                f"was in {pl.stage.value}"
            )
            self._vehicle_change(
                VehicleChange(ChangeKind.DISARMED_IN_FLIGHT, detail, v.vehicle_s), self.mono_s
            )

    def _watch_vehicle(self, is_leader: bool) -> None:
        """Readiness gate, vehicle changes seen from the tick, and stopping the mission."""
        self._re_request()
        link = self.link
        if link is not None:
            ep = link.endpoint
            ch = self.vwatch.identity.on_foreign_frames(ep.stats.other_system, ep.health.up)
            if ch is not None:
                self._vehicle_change(ch, self.mono_s)
        self._check_disarmed()
        departed = bool(self.plan.legs)
        self._tell(self.vwatch.step(self.mono_s, self.view.vehicle_s, departed))
        arming = self.pilot.stage is Stage.ARM
        self._tell(self.vwatch.refusals(arming, self.view.vehicle_s))
        abort = str(self.plan.extra.get("abort", ""))
        if abort and self.vwatch.stopped is None:
            self.vwatch.stopped = abort
            self.say(f"drone {self.drone_id}: mission aborted by the leader: {abort}")
        if not is_leader or self.plan.done:
            return
        why = self.vwatch.stopped or next(
            (st.stopped for d, st in sorted(self.statuses.items()) if st.stopped), ""
        )
        if why:
            extra = {**self.plan.extra, "abort": why}
            self.plan = replace(self.plan, done=True, note=f"aborted: {why}", extra=extra)
            self._last_plan = -1e9
            if self.vwatch.stopped is None:
                self.vwatch.stopped = why
            self.say(f"drone {self.drone_id} (leader): mission aborted: {why}")
            self._statustext(f"D{self.drone_id} mission aborted: {why}"[:50], 3)
            self._gcs_event(Event.MISSION_ABORTED)

    def _vehicle_ready_blocks(self) -> bool:
        """The vehicle's readiness holds the drone back: before the departure, and while a
        wait after a reboot runs."""
        if self.plan.legs and not self.vwatch.holding:
            return False
        return not self.vwatch.last.ready
