"""The companion core's envelope hooks (sans-IO): read the vehicle's, plan within the swarm's.

:class:`EnvelopeMixin` is mixed into :class:`~companion.app.core.CompanionCore`:

* every drone reads its own vehicle's envelope on link-up (:class:`~companion.app.
  vehicle_limits.VehicleLimits`), flies with ``profile_within(profile, own envelope)`` (its
  energy watch, forecasts and severities see its real battery and speed band), reports it in its
  status, and reports itself *not ready* until it is settled (so the swarm never departs on a
  plan made without it);
* the leader, before it composes a leg, plans at the slowest member: the
  :func:`~companion.core.envelope.swarm_envelope` of the envelopes in the statuses of every drone
  not lost, the composer rebuilt with ``speeds_within(SPEEDS_KMH, env)``,
  ``profile_within(profile, env)`` and its legs' take-off, climb, acceleration, braking and
  descent at ``phases_within(DEFAULT_PHASES, env)`` (the offline simulator's composers the same,
  :func:`~companion.core.plan_within.composer_within`) when that envelope changes (one log line
  each time).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from companion.app.autopilot import AutopilotIdentity
from companion.app.energy_learning import fit_moved
from companion.app.mission import MissionLeader
from companion.app.plan_hold import PlanHold
from companion.app.ports import VehiclePort
from companion.app.protocol import Plan, Status
from companion.app.vehicle import EnergyWatch
from companion.app.vehicle_limits import VehicleLimits
from companion.config import SwarmConfig
from companion.core.compose import SPEEDS_KMH, Composer, make_composer
from companion.core.energy import DroneProfile
from companion.core.energy_fit import EnergyFit, apply_fit
from companion.core.envelope import (
    Envelope,
    envelope_to_dict,
    phases_within,
    profile_within,
    speeds_within,
    swarm_envelope,
)
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.skyway import SkywayNetwork
from companion.link.codec import MessageReceived

__all__ = ["EnvelopeMixin"]


class EnvelopeMixin:
    """The envelope part of :class:`~companion.app.core.CompanionCore` (see the module)."""

    # provided by CompanionCore
    cfg: SwarmConfig
    drone_id: int
    net: SkywayNetwork
    profile: DroneProfile
    composer: Composer
    composer_name: str
    mission: MissionLeader
    watch: EnergyWatch
    plan_hold: PlanHold
    autopilot: AutopilotIdentity
    plan: Plan
    statuses: dict[int, Status]
    link: VehiclePort | None
    mono_s: float
    say: Callable[[str], None]
    # provided by EnergyLearningMixin
    _energy_profiles: Callable[..., None]
    swarm_energy_fit: Callable[[dict[int, Status], list[int]], EnergyFit]

    def _init_envelope(self) -> None:
        self.base_profile = self.profile
        """The configured profile (``swarm.profile``) before any envelope bounds it."""
        self.vlimits = VehicleLimits(
            self.cfg.envelope, self.cfg.vehicle_limits, self.profile.max_speed_m_s
        )
        self.planned_envelope: Envelope | None = None
        """The swarm envelope the leader's composer was last built with."""
        self.planned_fit: EnergyFit | None = None
        """The swarm's power correction it was built with (:mod:`companion.app.energy_learning`)."""
        self._vehicle_sysid: int | None = None
        if self.vlimits.settled:
            self._own_envelope(self.vlimits.envelope)

    def _envelope_link_up(self) -> None:
        self.vlimits.link_up()

    def _envelope_message(self, ev: MessageReceived) -> None:
        if ev.compid == 1:
            self._vehicle_sysid = ev.sysid
        was = self.vlimits.settled
        self.vlimits.on_message(ev.message, ev.sysid, ev.compid, self.mono_s)
        if self.vlimits.settled and not was:
            self._own_envelope(self.vlimits.envelope)

    def _envelope_tick(self) -> None:
        """Send the parameter requests due now; log and take the envelope once settled."""
        if self.link is None or self.vlimits.settled or self._vehicle_sysid is None:
            return
        msgs: list[Any] = self.vlimits.poll(
            self.mono_s, self.autopilot.autopilot, self._vehicle_sysid
        )
        for m in msgs:
            self.link.send_message(m)
        if self.vlimits.settled:
            self._own_envelope(self.vlimits.envelope)

    def _own_envelope(self, env: Envelope | None) -> None:
        for line in self.vlimits.take_log():
            self.say(f"drone {self.drone_id}: {line}")
        if env is None or not env.known:
            return
        own = profile_within(self.base_profile, env)
        self.profile = own
        self.watch.profile = own
        self._energy_profiles(again=True)  # the learned power correction on the new model
        # the plan watch judges climb and leg time at the rates this vehicle flies
        self.plan_hold.flight = phases_within(DEFAULT_PHASES, env)

    def envelope_report(self) -> dict[str, Any]:
        """The report's envelope part: this vehicle's, and the one the leader planned within."""
        own, planned = self.vlimits.envelope, self.planned_envelope
        return {
            "envelope": None if own is None else envelope_to_dict(own),
            "planned_envelope": None if planned is None else envelope_to_dict(planned),
        }

    @property
    def envelope_ready(self) -> bool:
        """This drone's envelope is settled (read, given up, or the config's)."""
        return self.vlimits.settled

    @property
    def envelope_wait(self) -> str:
        """The not-ready reason while the envelope is being read (``""`` once settled)."""
        return "" if self.vlimits.settled else "reading the vehicle's envelope (parameters)"

    def _plan_within(self) -> None:
        """The leader, before composing: rebuild the composer if the swarm envelope changed."""
        lost = set(self.plan.lost)
        envs = [
            s.envelope
            for d, s in self.statuses.items()
            if d not in lost and d in self.cfg.drone_ids and s.envelope is not None
        ]
        env = swarm_envelope(envs)
        members = [d for d in self.cfg.drone_ids if d not in lost]
        fit = self.swarm_energy_fit(self.statuses, members)
        if env == self.planned_envelope and not fit_moved(self.planned_fit, fit):
            return
        first = self.planned_envelope is None
        self.planned_envelope = env
        self.planned_fit = fit
        if first and not env.known and not fit.known:
            return  # nothing bounds the configured profile: keep the composer as built
        profile = apply_fit(profile_within(self.base_profile, env), fit)
        speeds = speeds_within(SPEEDS_KMH, env)
        flight = phases_within(DEFAULT_PHASES, env)
        self.composer = make_composer(self.composer_name, self.net, profile, speeds, flight)
        self.mission.composer = self.composer
        self.mission.profile = profile
        self.mission.speed_cap_m_s = None  # a speed flown (plan_hold) bounds the new one again
        lo, hi = min(speeds), max(speeds)
        band = f"{lo:g} km/h" if lo == hi else f"{lo:g}-{hi:g} km/h"
        self.say(
            f"drone {self.drone_id} (leader): planning within the swarm's envelope "
            f"({len(envs)} of {len(self.cfg.drone_ids)} drones): speeds {band}, base "
            f"{profile.base_speed_m_s:.1f} m/s, battery {profile.battery_capacity_mah:g} mAh at "
            f"{profile.battery_voltage_v:g} V; {env.describe()}; energy: {fit.describe()}"
        )
