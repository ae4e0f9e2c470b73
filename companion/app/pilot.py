"""Flies one planned leg with standard MAVLink commands (pure state machine).

Per leg: wait ``wait_before_s`` (vehicle time) -> ARM -> NAV_TAKEOFF to the cruise altitude ->
DO_CHANGE_SPEED + DO_REPOSITION to each node of the path in turn (inner nodes are overflown:
the next node is commanded once the drone is within ``overfly_m``) -> NAV_LAND on the last
node's pad. The speed follows the leg's phases (the second phase's DO_CHANGE_SPEED is sent when
the first phase's duration has elapsed since the cruise began). :meth:`Pilot.start_hop` lifts a
charged drone off its pad and lands it again next to it, which frees the pad for a drone waiting
at the node (pads are first come, first served; a charged drone otherwise keeps its pad until it
leaves). Commands are re-sent when the
vehicle does not do what was asked within ``resend_wall_s`` of wall time (after a link loss,
a refused command, a restart of the companion); a leg can be resumed mid-air.

How each step is spoken to the autopilot is the job of its flight flow
(:mod:`companion.app.flow`), chosen from HEARTBEAT.autopilot as the
:class:`~companion.app.autopilot.AutopilotIdentity` the pilot is given reports it (ArduPilot:
GUIDED mode, 0 in unused params, SET_POSITION_TARGET_GLOBAL_INT once DO_REPOSITION is
UNSUPPORTED; PX4: Takeoff / Hold / Land with AMSL altitudes; generic MAVLink otherwise). A
setpoint stream is re-sent every ``setpoint_every_wall_s``.

ARM refused (DENIED, FAILED, TEMPORARILY_REJECTED: "PreArm: Need 3D Fix") is retried after 1, 2,
4, 8, 8, ... s of wall time (:mod:`companion.app.arm_retry`); :attr:`Pilot.last_refusal` and
:attr:`Pilot.arm_refusals` tell the core about it.

``step(view, vehicle_s, wall_s)`` returns the :data:`~companion.app.flow.Action` objects to send
now (commands, and :class:`~companion.link.setpoints.PositionTarget` messages); the edge sends
them and calls :meth:`Pilot.command_failed` with the command and its result on a final failure.
"""

from __future__ import annotations

import enum

from companion.app.arm_retry import REFUSALS, ArmBackoff, ArmRefusal
from companion.app.autopilot import AutopilotIdentity
from companion.app.flow import Action, FlightFlow, flow_for
from companion.app.protocol import PlannedLeg
from companion.app.vehicle import VehicleView
from companion.core.flight_phases import DEFAULT_PHASES, brake_distance_m
from companion.core.skyway import SkywayNetwork, haversine_m
from companion.link import commands as cmds
from companion.link.commands import CommandSpec


class Stage(enum.Enum):
    """Where the pilot is in the current leg."""

    IDLE = "idle"
    WAIT = "wait"
    ARM = "arm"
    TAKEOFF = "takeoff"
    CRUISE = "cruise"
    LAND = "land"
    LANDED = "landed"


HOP_ALT_M = 3.0
"""Height of a pad-clearing hop."""


class Pilot:
    """Drives the vehicle through legs."""

    def __init__(
        self,
        net: SkywayNetwork,
        cruise_alt_m: float = DEFAULT_PHASES.cruise_alt_m,
        overfly_m: float = 40.0,
        resend_wall_s: float = 2.0,
        identity: AutopilotIdentity | None = None,
        setpoint_every_wall_s: float = 1.0,
    ) -> None:
        self.net = net
        self.identity = identity if identity is not None else AutopilotIdentity()
        """The autopilot's identity (fed by the caller); the flow follows it."""
        self.flow: FlightFlow = flow_for(self.identity.autopilot)
        self._flow_key = (self.identity.autopilot, self.identity.changes)
        self.setpoint_every_wall_s = setpoint_every_wall_s
        self._last_setpoint_wall = -1e9
        self.arm_backoff = ArmBackoff()
        self._sent: set[int] = set()
        self._stage_sent: tuple[int, ...] = ()
        self.cruise_alt_m = cruise_alt_m
        self.overfly_m = overfly_m
        self.resend_wall_s = resend_wall_s
        self.leg: PlannedLeg | None = None
        self.stage = Stage.IDLE
        self.waypoint = 1
        self.leg_start_vehicle_s: float | None = None
        self.cruise_start_vehicle_s: float | None = None
        self.commanded_m_s: float | None = None
        self.landed_vehicle_s: float | None = None
        self._last_sent_wall: float = -1e9
        self._phase_idx = 0
        self._force = True
        self.hopping = False
        self.hops = 0
        self._last_step_s: float | None = None
        self.log: list[str] = []

    # ------------------------------------------------------------------ control
    def start_leg(self, leg: PlannedLeg, vehicle_s: float, view: VehicleView) -> None:
        """Begin (or resume, if the vehicle is already airborne) ``leg``."""
        self.leg = leg
        self.leg_start_vehicle_s = vehicle_s
        self.landed_vehicle_s = None
        self._phase_idx = 0
        self._stage_sent = ()
        self._force = True
        if view.on_ground and self._dist_to(view, leg.path[-1]) < 30.0:
            self.stage = Stage.LANDED  # resumed after landing at the leg's end
            self.landed_vehicle_s = vehicle_s
            return
        if view.on_ground:
            self.stage = Stage.WAIT if leg.wait_before_s > 0 else Stage.ARM
            self.waypoint = 1
            self.cruise_start_vehicle_s = None
            return
        # resume mid-air: continue from the nearest remaining node
        self.stage = Stage.CRUISE
        self.cruise_start_vehicle_s = vehicle_s
        self.waypoint = self._nearest_waypoint(view)

    def start_hop(self) -> None:
        """Lift off the pad and land again at the same node (frees the pad)."""
        if self.leg is None or self.busy:
            return
        self.hopping = True
        self.hops += 1
        self.stage = Stage.ARM
        self._stage_sent = ()
        self._force = True

    def command_failed(
        self, spec: CommandSpec | None = None, result: int | None = None, at_s: float = 0.0
    ) -> None:
        """A command finally failed (``spec`` None: re-send everything, e.g. link back).

        ARM refused (``result`` DENIED / FAILED / TEMPORARILY_REJECTED at ``at_s``, wall time)
        waits for the back-off; a failure that makes the flow change its way (DO_REPOSITION
        UNSUPPORTED, NAV_LAND refused) or no answer re-sends at the next step; other refusals
        wait for the usual re-send interval (no re-send storm at the ACK rate).
        """
        if spec is None:
            self._force = True
            return
        if spec.command not in self._sent:
            return  # not the pilot's (e.g. the AUTOPILOT_VERSION request)
        arming = spec.command == cmds.MAV_CMD_COMPONENT_ARM_DISARM and spec.params[0] == 1.0
        if arming and result is not None and result in REFUSALS:
            ref = self.arm_backoff.refused(result, at_s)
            self._force = True  # re-sent as soon as the back-off is over
            self.log.append(
                f"ARM {ref.result_name} (refusal {ref.attempt}), retry in {ref.retry_in_s:g} s"
            )
            return
        if self.flow.refused(spec, result):
            why = "no answer" if result is None else cmds.result_name(result)
            self.log.append(f"{spec.name} {why}: the {self.flow.name} flow falls back")
            self._force = True
        elif result is None:
            self._force = True

    @property
    def last_refusal(self) -> ArmRefusal | None:
        """The latest refused ARM (result, time, attempt), if any."""
        return self.arm_backoff.last

    @property
    def arm_refusals(self) -> int:
        """How many ARMs were refused so far."""
        return self.arm_backoff.refusals

    @property
    def busy(self) -> bool:
        """Flying (or about to fly) a leg."""
        return self.stage not in (Stage.IDLE, Stage.LANDED)

    # ------------------------------------------------------------------ helpers
    def _node_pos(self, node_id: int) -> tuple[float, float]:
        n = self.net.node(node_id)
        return n.lat_deg, n.lon_deg

    def _dist_to(self, view: VehicleView, node_id: int) -> float:
        if view.lat_deg is None or view.lon_deg is None:
            return float("inf")
        lat, lon = self._node_pos(node_id)
        return haversine_m(view.lat_deg, view.lon_deg, lat, lon)

    def _nearest_waypoint(self, view: VehicleView) -> int:
        assert self.leg is not None
        path = self.leg.path
        dists = [self._dist_to(view, n) for n in path]
        j = min(range(len(path)), key=lambda i: dists[i])
        if j < len(path) - 1 and dists[j] < self.overfly_m:
            j += 1
        return max(1, j)

    def _speed(self, vehicle_s: float) -> float:
        assert self.leg is not None
        phases = self.leg.phases
        if self.cruise_start_vehicle_s is None or len(phases) == 1:
            return phases[0][1]
        if vehicle_s - self.cruise_start_vehicle_s >= phases[0][0]:
            return phases[-1][1]
        return phases[0][1]

    def _due(self, wall_s: float) -> bool:
        if self._force or wall_s - self._last_sent_wall >= self.resend_wall_s:
            self._force = False
            self._last_sent_wall = wall_s
            return True
        return False

    def _goto(self, vehicle_s: float, wall_s: float, *, refresh: bool = False) -> list[Action]:
        assert self.leg is not None
        v = self._speed(vehicle_s)
        self.commanded_m_s = v
        lat, lon = self._node_pos(self.leg.path[self.waypoint])
        self._last_setpoint_wall = wall_s
        acts = self.flow.goto(lat, lon, self.cruise_alt_m, v, self.identity, refresh=refresh)
        return self._note(acts)

    def _note(self, acts: list[Action]) -> list[Action]:
        for a in acts:
            if isinstance(a, CommandSpec):
                self._sent.add(a.command)
        return acts

    def _stage_send(self, acts: list[Action], wall_s: float) -> list[Action]:
        """``acts`` now if they differ from the last sent in this stage, or when due."""
        key = tuple(a.command if isinstance(a, CommandSpec) else -1 for a in acts)
        if not acts:
            return []
        if key != self._stage_sent:
            self._force = True
        if self._due(wall_s):
            self._stage_sent = key
            return self._note(acts)
        return []

    def _sync_flow(self) -> None:
        key = (self.identity.autopilot, self.identity.changes)
        if key != self._flow_key:
            self._flow_key = key
            self.flow = flow_for(self.identity.autopilot)
            self._force = True
            self.log.append(f"flight flow: {self.flow.name}")

    # ------------------------------------------------------------------ step
    def step(self, view: VehicleView, vehicle_s: float, wall_s: float) -> list[Action]:
        """What to send now for the current leg (commands and setpoint messages)."""
        self._sync_flow()
        leg = self.leg
        if leg is None or self.stage in (Stage.IDLE, Stage.LANDED):
            return []
        if self.stage is Stage.WAIT:
            assert self.leg_start_vehicle_s is not None
            if vehicle_s - self.leg_start_vehicle_s < leg.wait_before_s:
                return []
            self.stage = Stage.ARM
            self._force = True
        if self.stage is Stage.ARM:
            if view.armed:
                self.arm_backoff.armed()
                self.stage = Stage.TAKEOFF
                self._stage_sent = ()
                self._force = True
            elif self.arm_backoff.waiting(wall_s):
                return []
            else:
                return self._stage_send(self.flow.arm(self.identity), wall_s)
        if self.stage is Stage.TAKEOFF:
            target = HOP_ALT_M if self.hopping else self.cruise_alt_m
            if self.hopping and not view.on_ground and view.rel_alt_m >= target - 0.5:
                self.stage = Stage.LAND
                self._force = True
            elif not view.on_ground and view.rel_alt_m >= target - 1.5:
                self.stage = Stage.CRUISE
                self.cruise_start_vehicle_s = vehicle_s
                self._force = True
            elif not view.armed:
                self.stage = Stage.ARM
                self._stage_sent = ()
                self._force = True
                return []
            elif view.on_ground:
                return self._stage_send(self.flow.takeoff(target, self.identity), wall_s)
            else:
                return []
        if self.stage is Stage.CRUISE:
            last = len(leg.path) - 1
            out: list[Action] = []
            d = self._dist_to(view, leg.path[self.waypoint])
            # overfly radius: at least overfly_m, more when the steps are far apart in vehicle
            # time (a sped-up vehicle), so an inner node is not missed between two steps
            dt = 0.0 if self._last_step_s is None else max(0.0, vehicle_s - self._last_step_s)
            # and never shorter than the braking distance (a drone overflying an inner node
            # must not brake for it)
            radius = max(
                self.overfly_m,
                1.5 * view.groundspeed_m_s * dt,
                brake_distance_m(view.groundspeed_m_s),
            )
            self._last_step_s = vehicle_s
            if self.waypoint < last and d < radius:
                self.waypoint += 1
                self._force = True
            elif self.waypoint == last and d < self.flow.arrive_m and view.groundspeed_m_s < 1.0:
                self.stage = Stage.LAND
                self.commanded_m_s = None
                self._force = True
            if self.stage is Stage.CRUISE:
                v = self._speed(vehicle_s)
                if v != self.commanded_m_s:
                    self._force = True
                    self.log.append(f"speed {v * 3.6:.0f} km/h at {vehicle_s:.0f} s")
                stalled = view.groundspeed_m_s < 0.5 and d > 3.0
                if self._force or (stalled and self._due(wall_s)):
                    self._force = False
                    self._last_sent_wall = wall_s
                    out = self._goto(vehicle_s, wall_s)
                elif (
                    self.flow.streams_setpoints
                    and wall_s - self._last_setpoint_wall >= self.setpoint_every_wall_s
                ):
                    out = self._goto(vehicle_s, wall_s, refresh=True)
                return out
        if self.stage is Stage.LAND:
            if view.on_ground:
                self.stage = Stage.LANDED
                if self.hopping:
                    self.hopping = False  # the leg's landing time stays as it was
                else:
                    self.landed_vehicle_s = vehicle_s
                return []
            descending = view.climb_m_s < -0.2
            if self._force or (not descending and self._due(wall_s)):
                self._force = False
                self._last_sent_wall = wall_s
                lat, lon = self._node_pos(leg.path[-1])
                return self._note(self.flow.land(lat, lon, self.identity))
        return []
