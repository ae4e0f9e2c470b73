"""The plan-conformance watch in the companion (pure glue, issue 17 item 3).

:class:`PlanHold` feeds the pilot's current leg and the vehicle view to a
:class:`~companion.app.plan_watch.PlanWatch` (a sample per decision tick, take-off and cruise
only; pad-clearing hops are not legs). The core announces what it returns (one log line with
commanded vs achieved, a STATUSTEXT, the ground-station event
:attr:`~companion.mavlink.names.Event.PLAN_NOT_HELD`) and puts the speed flown in its status
(:attr:`companion.app.protocol.Status.flown_m_s`).

The leader, before composing the next leg, calls :func:`replan_within`: the slowest speed any
drone of the swarm was measured to fly when it could not hold its plan becomes the swarm's top
speed (the slowest member bounds the swarm); the leader's composer is rebuilt to choose from the
speed set capped at it (:func:`companion.core.plan_within.composer_within`), and the leg just
flown is re-timed at it (:attr:`companion.app.mission.MissionLeader.speed_cap_m_s`), so the rest
of the delivery is planned with the speed actually flown.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, replace

from companion.app.mission import MissionLeader
from companion.app.pilot import Pilot, Stage
from companion.app.plan_watch import LegPlan, PlanNotHeld, PlanWatch, Sample, WatchSettings
from companion.app.protocol import PlannedLeg, Status
from companion.app.vehicle import VehicleView
from companion.core.compose.base import leg_travel_s
from companion.core.energy import DroneProfile
from companion.core.envelope import Envelope, merge
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases
from companion.core.plan_within import composer_within
from companion.core.skyway import SkywayNetwork, haversine_m

__all__ = ["PlanHold", "remaining_m", "replan_within"]


def remaining_m(net: SkywayNetwork, leg: PlannedLeg, waypoint: int, view: VehicleView) -> float:
    """Distance still to fly along ``leg``'s path from the vehicle, heading for node
    ``path[waypoint]`` (straight segments, as the pilot flies them); ``inf`` without a
    position."""
    if view.lat_deg is None or view.lon_deg is None:
        return float("inf")
    path = leg.path
    k = min(max(1, waypoint), len(path) - 1)
    n = net.node(path[k])
    d = haversine_m(view.lat_deg, view.lon_deg, n.lat_deg, n.lon_deg)
    for a, b in zip(path[k:], path[k + 1 :], strict=False):
        na, nb = net.node(a), net.node(b)
        d += haversine_m(na.lat_deg, na.lon_deg, nb.lat_deg, nb.lon_deg)
    return d


class PlanHold:
    """One drone's plan watch over its pilot's legs."""

    def __init__(
        self,
        net: SkywayNetwork,
        settings: WatchSettings | None = None,
        flight: FlightPhases = DEFAULT_PHASES,
    ) -> None:
        self.net = net
        self.flight = flight
        """The leg profile the composers plan with (the planned leg times)."""
        self.watch = PlanWatch(settings)
        self._leg_index: int | None = None

    @property
    def flown_m_s(self) -> float | None:
        """The lowest speed measured as flown when the speed did not hold (for the status)."""
        return self.watch.flown_m_s

    def update(self, pilot: Pilot, view: VehicleView) -> PlanNotHeld | None:
        """One look at the vehicle; a :class:`PlanNotHeld` when a check fails (once per leg and
        kind)."""
        leg, t = pilot.leg, view.vehicle_s
        if leg is None or t is None or pilot.hopping:
            return None
        if pilot.stage not in (Stage.TAKEOFF, Stage.CRUISE):
            return None
        if self._leg_index != leg.index:
            self._leg_index = leg.index
            planned_s = leg_travel_s(leg.speed_phases, self.flight)
            fp = replace(self.flight, cruise_alt_m=pilot.cruise_alt_m)
            self.watch.start_leg(LegPlan(leg.index, planned_s, fp), t)
        cruising = pilot.stage is Stage.CRUISE
        return self.watch.observe(
            Sample(
                t,
                cruising,
                pilot.commanded_m_s if cruising else None,
                view.groundspeed_m_s,
                view.climb_m_s,
                view.rel_alt_m,
                remaining_m(self.net, leg, pilot.waypoint, view),
                climbing=not cruising,
                heading_to=pilot.waypoint,
            )
        )

    def report(self) -> dict[str, object]:
        """For the delivery report: every judgement, the speed flown, samples dropped."""
        return {
            "events": [asdict(e) for e in self.watch.events],
            "flown_m_s": self.watch.flown_m_s,
            "flown_climb_m_s": self.watch.flown_climb_m_s,
            "samples_dropped": self.watch.samples_dropped,
        }


def replan_within(
    mission: MissionLeader,
    statuses: Mapping[int, Status],
    composer_name: str,
    net: SkywayNetwork,
    profile: DroneProfile,
    planned_within: Envelope | None = None,
) -> str | None:
    """The leader: bound the rest of the plan by the slowest speed flown (see the module's
    notes): the composer is rebuilt within ``Envelope(max_speed_m_s=flown, source="flown")``
    merged into ``planned_within`` (what the leader plans with otherwise: the swarm's envelope
    read from the vehicles); a line saying so when the bound tightens, else ``None``."""
    flown = [
        (s.flown_m_s, d)
        for d, s in sorted(statuses.items())
        if s.flown_m_s is not None and s.flown_m_s > 0.0
    ]
    if not flown:
        return None
    cap, who = min(flown)
    old = mission.speed_cap_m_s
    if old is not None and cap >= old - 1e-6:
        return None
    env = merge(planned_within or Envelope(), Envelope(max_speed_m_s=cap, source="flown"))
    mission.composer = composer_within(composer_name, net, profile, env)
    mission.speed_cap_m_s = cap
    return (
        f"drone {who} flies at most {cap:.1f} m/s ({cap * 3.6:.0f} km/h): the rest of the "
        f"delivery is planned at that speed (the slowest member bounds the swarm)"
    )
