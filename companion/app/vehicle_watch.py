"""The companion's watch over its vehicle's readiness and identity (pure).

:class:`VehicleWatch` joins :class:`~companion.app.readiness.ReadinessCheck`, the
:class:`~companion.app.departure.DepartureGate` and the reboot/replacement signs of
:mod:`companion.app.reboot`, and tells the core what to say as :class:`Notice` objects (a log
line, a short STATUSTEXT, a ground-station :class:`~companion.mavlink.names.Event`); the core
sends them and acts on :attr:`VehicleWatch.stopped` and :attr:`VehicleWatch.resume_needed`.

What happens on a change (the decision, documented in docs/companion.md "Readiness and vehicle
changes"):

* **rebooted** (``time_boot_ms`` backwards) or **disarmed in flight**: logged, shown, recorded;
  readiness is awaited again (a fresh check for a reboot: the autopilot starts from nothing),
  bounded by ``ready_timeout_s`` from the change; the core takes a fresh pilot (whose flow the
  restarted autopilot has not seen yet). A vehicle standing on the ground at a node then holds
  the interrupted leg for the leader to re-compose the rest from there
  (:mod:`companion.app.recompose`); an airborne one, or one off the network, flies the leg
  again from where it is (``Pilot.start_leg`` resumes from the ground or mid-air).
* **autopilot changed** (same system id, other MAV_AUTOPILOT): as a reboot (another firmware is
  a restart with other flows: the fresh pilot picks its flow from the new heartbeat).
* **system id changed**: the mission stops with the reason: the swarm configuration binds the
  drone id to its vehicle's system id (signing, peers, the ground station), so this companion
  cannot fly another system.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from companion.app.departure import DepartureGate
from companion.app.readiness import Readiness, ReadinessCheck
from companion.app.reboot import ChangeKind, IdentityWatch, VehicleChange
from companion.mavlink.dialect import mavlink2
from companion.mavlink.names import Event

__all__ = ["Notice", "VehicleWatch"]

M = mavlink2


@dataclass(frozen=True)
class Notice:
    """Something to tell: ``line`` for the log, ``text`` (≤ 50 characters) as STATUSTEXT with
    ``severity``, and ``event`` for the ground station."""

    line: str
    text: str
    event: Event
    severity: int = M.MAV_SEVERITY_INFO


class VehicleWatch:
    """Readiness and vehicle changes of one drone (see the module notes).

    Parameters
    ----------
    drone_id : int
        This drone.
    ready_timeout_s : float
        The bounded wait (``SwarmConfig.ready_timeout_s``).
    """

    def __init__(self, drone_id: int, ready_timeout_s: float) -> None:
        self.drone_id = drone_id
        self.readiness = ReadinessCheck()
        self.gate = DepartureGate(drone_id, ready_timeout_s)
        self.identity = IdentityWatch()
        self.changes: list[dict[str, Any]] = []
        """Every vehicle change (for the report)."""
        self.reasons: list[dict[str, Any]] = []
        """Every not-ready reason shown, with its vehicle time (for the report)."""
        self.stopped: str | None = None
        """Why this companion stopped the mission (``None``: it did not)."""
        self.resume_needed = False
        """An interrupted leg must be flown again once ready (the core clears it)."""
        self._departure_started = False
        self.refused: list[dict[str, Any]] = []
        """The autopilot's refusal texts while the pilot was arming (for the report)."""
        self._refusal_s: float | None = None
        self._refusal_text = ""
        self.last = Readiness(False, "no heartbeat from the autopilot")

    # ------------------------------------------------------------------ inputs
    def on_message(self, m: Any, sysid: int, now_s: float) -> VehicleChange | None:
        """One message of the autopilot (component 1); a change of identity is returned."""
        self.readiness.on_message(m, now_s)
        if m.get_type() != "HEARTBEAT" or m.autopilot == M.MAV_AUTOPILOT_INVALID:
            return None
        if m.type == M.MAV_TYPE_GCS:
            return None
        return self.identity.on_heartbeat(sysid, int(m.autopilot), int(m.type))

    def on_change(self, ch: VehicleChange, now_s: float, busy: bool) -> list[Notice]:
        """React to ``ch`` at monotonic ``now_s`` (``busy``: the pilot was flying a leg)."""
        d = self.drone_id
        when = "" if ch.vehicle_s is None else f" at vehicle clock {ch.vehicle_s:.1f} s"
        self.changes.append({**asdict(ch), "kind": ch.kind.value, "mono_s": now_s, "busy": busy})
        if ch.kind is ChangeKind.SYSID_CHANGED:
            reason = f"drone {d} vehicle replaced: {ch.detail}"
            return [
                Notice(
                    f"drone {d}: vehicle replaced{when}: {ch.detail}",
                    f"D{d} vehicle replaced: {ch.detail}",
                    Event.VEHICLE_REPLACED,
                    M.MAV_SEVERITY_CRITICAL,
                ),
                *self.stop(reason),
            ]
        if ch.kind in (ChangeKind.REBOOTED, ChangeKind.AUTOPILOT_CHANGED):
            self.readiness = ReadinessCheck()  # the autopilot starts from nothing
        self.resume_needed = self.resume_needed or busy
        self.gate.restart(now_s, f"after the vehicle {ch.kind.value}")
        event = Event.VEHICLE_REPLACED if ch.replaced else Event.VEHICLE_REBOOTED
        then = "the leg resumes when it is ready" if busy else "waiting for it to be ready"
        return [
            Notice(
                f"drone {d}: vehicle {ch.kind.value}{when} ({ch.detail}); {then}",
                f"D{d} vehicle {ch.kind.value}; re-planning",
                event,
                M.MAV_SEVERITY_WARNING,
            )
        ]

    def stop(self, reason: str) -> list[Notice]:
        """Stop the mission with ``reason`` (once)."""
        if self.stopped is not None:
            return []
        self.stopped = reason
        return [Notice(reason, reason, Event.MISSION_ABORTED, M.MAV_SEVERITY_ERROR)]

    # ------------------------------------------------------------------ the tick
    @property
    def holding(self) -> bool:
        """A readiness wait is running (the drone is not ready to depart or resume)."""
        return self.gate.waiting

    def step(self, now_s: float, vehicle_s: float | None, departed: bool) -> list[Notice]:
        """The gate at monotonic ``now_s``: starts the departure wait at the first heartbeat
        (unless the swarm ``departed`` already), shows reason changes, ends or times out."""
        first = self.readiness.first_heartbeat_s
        if not departed and not self._departure_started and first is not None:
            self._departure_started = True
            self.gate.start(first, "departure")
        r = self.readiness.check(now_s)
        self.last = r
        if not departed and self._departure_started and not r.ready:
            self.gate.start(now_s, "departure")  # not ready again before leaving: a new wait
        if departed and self.gate.waiting and self.gate.why == "departure":
            self.gate.cancel()  # the swarm left (a companion restarted mid-mission adopted it)
        if self.stopped is not None or not self.gate.waiting:
            return []
        st = self.gate.step(r, now_s)
        d = self.drone_id
        out: list[Notice] = []
        if st.new_reason:
            self.reasons.append({"vehicle_s": vehicle_s, "mono_s": now_s, "reason": st.new_reason})
            out.append(
                Notice(
                    f"drone {d}: vehicle not ready ({self.gate.why}): {st.new_reason}",
                    f"D{d} not ready: {st.new_reason}",
                    Event.NOT_READY,
                    M.MAV_SEVERITY_WARNING,
                )
            )
        if st.became_ready:
            why, took = self.gate.waited_s[-1]
            self.reasons.append({"vehicle_s": vehicle_s, "mono_s": now_s, "reason": ""})
            out.append(
                Notice(
                    f"drone {d}: vehicle ready ({why}) after {took:.1f} s",
                    f"D{d} vehicle ready",
                    Event.VEHICLE_READY,
                )
            )
        if st.timed_out is not None:
            out.extend(self.stop(st.timed_out))
        return out

    def refusals(self, arming: bool, vehicle_s: float | None) -> list[Notice]:
        """While the pilot asks the vehicle to arm (``arming``), each new refusal text of the
        autopilot (``PreArm: ...``, ``Arming denied ...``) is told once; it goes in the report
        (``refused``) too."""
        r = self.readiness
        if not arming or not r.text or r.text_s == self._refusal_s:
            return []
        self._refusal_s = r.text_s
        if r.text == self._refusal_text:
            return []
        self._refusal_text = r.text
        self.refused.append({"vehicle_s": vehicle_s, "text": r.text})
        d = self.drone_id
        return [
            Notice(
                f"drone {d}: the autopilot refuses to arm: {r.text}",
                f"D{d} {r.text}",
                Event.NOT_READY,
                M.MAV_SEVERITY_WARNING,
            )
        ]

    def report(self) -> dict[str, Any]:
        """The readiness part of the report."""
        return {
            "ready": self.last.ready,
            "reason": self.last.reason,
            "autopilot_text": self.last.autopilot_text,
            "waits_s": [{"why": w, "took_s": t} for w, t in self.gate.waited_s],
            "reasons": self.reasons,
            "vehicle_changes": self.changes,
            "refused": self.refused,
            "stopped": self.stopped,
        }
