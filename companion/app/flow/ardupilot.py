"""ArduPilot (ArduCopter) flight flow: GUIDED mode, 0 in unused params, setpoint fallback (pure).

What ArduPilot and MAVSDK prescribe, and what the flow sends:

* **GUIDED before takeoff.** ArduCopter flies NAV_TAKEOFF only in GUIDED (elsewhere it answers
  FAILED); the documented sequence is "set the mode to GUIDED, arm, take off" (ArduPilot dev
  docs, *Copter Commands in Guided Mode*,
  https://ardupilot.org/dev/docs/copter-commands-in-guided-mode.html ; DroneKit guide *Taking
  Off*). :meth:`ArduPilotFlow.arm` sends DO_SET_MODE (p1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
  p2 = 4 GUIDED) before ARM, :meth:`~ArduPilotFlow.takeoff` waits for the HEARTBEAT to say GUIDED
  (re-sending the mode change) and every go-to re-sends it when the vehicle left GUIDED.
* **0, never NaN, in unused params.** MAVSDK ``MavlinkCommandSender::maybe_reserved`` fills
  params a command leaves unset with 0 for ArduPilot (NaN for other autopilots); NaN in
  NAV_TAKEOFF p4..p6 crashed an ArduCopter 4.0 SITL with a floating point exception. Every
  COMMAND_LONG/INT of this flow has 0 wherever ArduPilot does not define the parameter
  (NAV_TAKEOFF p1..p6, DO_REPOSITION p3/p4, NAV_LAND p1..p4 and p7).
  ArduCopter is armed only once its HEARTBEAT says GUIDED (a mode change can revert).
* **Go-to.** DO_REPOSITION as COMMAND_INT (GLOBAL_RELATIVE_ALT_INT, p2 =
  MAV_DO_REPOSITION_FLAGS_CHANGE_MODE). Older ArduCopter (4.0) answers it UNSUPPORTED: the flow
  then steers by SET_POSITION_TARGET_GLOBAL_INT (frame 6, position-only type mask 3576, "Copter
  Commands in Guided Mode"), re-sent periodically by the pilot, and remembers that for the rest
  of the link's life. It starts that way when AUTOPILOT_VERSION lacks
  MAV_PROTOCOL_CAPABILITY_COMMAND_INT.
* **Speed.** DO_CHANGE_SPEED p1 = 1 (ground speed), p2 m/s, p3 -1 (throttle unchanged).
* **Landing.** NAV_LAND at the pad once there (ArduCopter switches to LAND and descends where it
  is); when NAV_LAND is refused, DO_SET_MODE LAND (custom mode 9) from then on (Copter flight
  modes: LAND = 9).
"""

from __future__ import annotations

from typing import Final

from companion.app.autopilot import CAP_COMMAND_INT, AutopilotIdentity
from companion.app.flow.base import Action, FlightFlow, set_mode
from companion.link import commands as cmds
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget

__all__ = ["COPTER_GUIDED", "COPTER_LAND", "ArduPilotFlow"]

COPTER_GUIDED: Final = 4
COPTER_LAND: Final = 9
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: Final = 6
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: Final = 1.0


def guided() -> CommandSpec:
    """DO_SET_MODE GUIDED (p1 custom-mode flag, p2 4, 0 elsewhere)."""
    return set_mode(float(COPTER_GUIDED))


def takeoff(alt_rel_m: float) -> CommandSpec:
    """NAV_TAKEOFF to ``alt_rel_m`` above home (p7), 0 in p1..p6 (ArduCopter ignores them)."""
    if not alt_rel_m > 0:
        raise ValueError(f"takeoff altitude must be positive (got {alt_rel_m})")
    return CommandSpec(cmds.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt_rel_m))


def reposition(lat_deg: float, lon_deg: float, alt_rel_m: float, speed_m_s: float) -> CommandSpec:
    """DO_REPOSITION as COMMAND_INT, relative altitude, p2 change-mode flag, p3/p4 0."""
    spec = cmds.reposition(lat_deg, lon_deg, alt_rel_m, speed_m_s=speed_m_s)
    p = spec.params
    params = (p[0], MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, 0.0, p[4], p[5], p[6])
    return CommandSpec(spec.command, params, use_int=True, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def land(lat_deg: float, lon_deg: float) -> CommandSpec:
    """NAV_LAND at lat/lon (p5/p6), 0 in p1..p4 and p7."""
    return CommandSpec(cmds.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, 0.0, lat_deg, lon_deg, 0.0))


class ArduPilotFlow(FlightFlow):
    """ArduCopter as it really behaves (see the module docstring)."""

    name = "ardupilot"
    arrive_m = 1.5
    """ArduCopter 4.0 ignores NAV_LAND's lat/lon and lands where it is: land only once over the
    pad (the SITL stops 0.5 m from a position target)."""

    def __init__(self) -> None:
        self.reposition_unsupported = False
        """DO_REPOSITION was answered UNSUPPORTED: setpoints for the rest of the link's life."""
        self.land_by_mode = False
        """NAV_LAND was refused: land by DO_SET_MODE LAND."""

    def use_setpoints(self, ident: AutopilotIdentity) -> bool:
        """Steer by SET_POSITION_TARGET_GLOBAL_INT rather than DO_REPOSITION."""
        return self.reposition_unsupported or ident.has_capability(CAP_COMMAND_INT) is False

    @property
    def streams_setpoints(self) -> bool:
        """Setpoints are re-sent periodically once DO_REPOSITION is known unsupported."""
        return self.reposition_unsupported

    @staticmethod
    def _in_guided(ident: AutopilotIdentity) -> bool:
        return ident.mode == "GUIDED"

    def arm(self, ident: AutopilotIdentity) -> list[Action]:
        """ARM once the HEARTBEAT says GUIDED; DO_SET_MODE GUIDED until then.

        A real ArduCopter 4.0 SITL accepted GUIDED 0.6 s after boot, reported it in one
        HEARTBEAT and fell back to STABILIZE; an ARM sent with the mode change then armed in
        STABILIZE. So the mode is confirmed from HEARTBEAT.custom_mode before ARM.
        """
        return [cmds.arm()] if self._in_guided(ident) else [guided()]

    def takeoff(self, alt_rel_m: float, ident: AutopilotIdentity) -> list[Action]:
        """NAV_TAKEOFF once the vehicle reports GUIDED; DO_SET_MODE GUIDED until then."""
        if not self._in_guided(ident):
            return [guided()]
        return [takeoff(alt_rel_m)]

    def goto(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_rel_m: float,
        speed_m_s: float,
        ident: AutopilotIdentity,
        *,
        refresh: bool = False,
    ) -> list[Action]:
        """DO_CHANGE_SPEED + DO_REPOSITION, or + SET_POSITION_TARGET_GLOBAL_INT (see above)."""
        out: list[Action] = [] if self._in_guided(ident) else [guided()]
        if not refresh:
            out.append(cmds.change_speed(speed_m_s))
        if self.use_setpoints(ident):
            out.append(PositionTarget(lat_deg, lon_deg, alt_rel_m))
        else:
            out.append(reposition(lat_deg, lon_deg, alt_rel_m, speed_m_s))
        return out

    def land(self, lat_deg: float, lon_deg: float, ident: AutopilotIdentity) -> list[Action]:
        """NAV_LAND at the pad, or DO_SET_MODE LAND once NAV_LAND was refused."""
        if self.land_by_mode:
            return [] if ident.mode == "LAND" else [set_mode(float(COPTER_LAND))]
        return [land(lat_deg, lon_deg)]

    def refused(self, spec: CommandSpec, result: int | None) -> bool:
        """DO_REPOSITION UNSUPPORTED -> setpoints; NAV_LAND refused -> LAND mode."""
        if spec.command == cmds.MAV_CMD_DO_REPOSITION and result == cmds.RESULT_UNSUPPORTED:
            changed = not self.reposition_unsupported
            self.reposition_unsupported = True
            return changed
        if spec.command == cmds.MAV_CMD_NAV_LAND and result is not None:
            changed = not self.land_by_mode
            self.land_by_mode = True
            return changed
        return False
