"""The core's glue to re-composition after a vehicle change (sans-IO).

:class:`RecomposeMixin` is mixed into :class:`~companion.app.core.CompanionCore`; the decision
is pure (:func:`companion.app.recompose.recompose_due`). Here:

* every companion: the node it stands at (:meth:`RecomposeMixin._at_node`, for its status);
  a leg interrupted by a vehicle change while the vehicle now stands on the ground at a node
  is *not* flown again at once: the companion holds it (``_abandoned``) for the leader to
  re-compose from that node, and flies it again only when the leader says so
  (``plan.extra["refly"]``: the drones stand at different nodes);
* the leader: at each tick, the decision; ``compose`` appends the leg
  :meth:`~companion.app.mission.MissionLeader.recompose` gives.
* every companion: the take-off of a leg to the destination is held until the plan's
  :attr:`~companion.app.protocol.PlannedLeg.takeoff_s` on the mission clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from companion.app.mission import MissionLeader
from companion.app.pilot import Pilot
from companion.app.protocol import Plan, PlannedLeg, Status
from companion.app.recompose import change_counts, recompose_due
from companion.app.vehicle import VehicleView
from companion.app.vehicle_watch import VehicleWatch
from companion.config import SwarmConfig
from companion.core.skyway import SkywayNetwork, haversine_m
from companion.mavlink.names import Event

__all__ = ["AT_NODE_M", "RecomposeMixin"]

AT_NODE_M = 30.0
"""A drone on the ground this close to a node stands at it (the pilot's landed radius)."""


class RecomposeMixin:
    """Re-composition after vehicle changes (see the module notes)."""

    # provided by CompanionCore
    cfg: SwarmConfig
    drone_id: int
    net: SkywayNetwork
    view: VehicleView
    pilot: Pilot
    plan: Plan
    statuses: dict[int, Status]
    mission: MissionLeader
    vwatch: VehicleWatch
    mono_s: float
    say: Callable[[str], None]
    _last_plan: float
    _resume_wait_s: float | None

    def _statustext(self, text: str, severity: int = 6) -> None:
        raise NotImplementedError

    def _gcs_event(self, event: Event) -> None:
        raise NotImplementedError

    def _live(self) -> list[int]:
        raise NotImplementedError

    def _clock(self, vehicle_s: float | None) -> str:
        raise NotImplementedError

    def _init_recompose(self) -> None:
        self._abandoned: int | None = None
        """The leg index a vehicle change interrupted and this companion holds (not re-flown
        until the leader re-composes or says ``refly``)."""
        self._mixed_since: float | None = None

    def _at_node(self) -> int | None:
        """The node this drone stands at (on the ground, within :data:`AT_NODE_M`)."""
        v = self.view
        if v.lat_deg is None or v.lon_deg is None or not v.on_ground:
            return None
        best: tuple[float, int] | None = None
        for n in self.net.nodes:
            d = haversine_m(v.lat_deg, v.lon_deg, n.lat_deg, n.lon_deg)
            if d <= AT_NODE_M and (best is None or d < best[0]):
                best = (d, n.node_id)
        return None if best is None else best[1]

    def _change_count(self) -> int:
        """Vehicle changes seen (every kind but a system-id change, which stops the mission)."""
        return sum(1 for c in self.vwatch.changes if c["kind"] != "system id changed")

    # ------------------------------------------------------------------ every companion
    def _hold_interrupted(self, leg: PlannedLeg) -> bool:
        """Whether the fly step must not start ``leg`` now: it is the leg a vehicle change
        interrupted and the vehicle stands at a node (held for the leader), unless the leader
        said to fly it again."""
        refly = self.plan.extra.get("refly", [])
        again = isinstance(refly, list) and self.drone_id in refly
        if self._abandoned == leg.index:
            if not again:
                return True
            self._abandoned = None
            self._resume_wait_s = 0.0
            self.say(f"drone {self.drone_id}: flying leg {leg.index + 1} again (the leader's word)")
            return False
        if self._resume_wait_s is None or again:
            return False
        node = self._at_node()
        if node is None:
            return False  # airborne or off the network: resume from where it is
        self._abandoned = leg.index
        self._resume_wait_s = None
        self.vwatch.resume_needed = False
        self.say(
            f"drone {self.drone_id}: leg {leg.index + 1} interrupted by the vehicle change; the "
            f"vehicle stands at node {node}: waiting for the leader to re-compose from there"
        )
        return True

    def _takeoff_hold(self, leg: PlannedLeg, vehicle_s: float) -> PlannedLeg:
        """``leg`` with its wait counted to the plan's take-off time (a leg to the destination)."""
        t0 = self.plan.t0_vehicle_s
        if leg.takeoff_s is None or t0 is None:
            return leg
        return replace(leg, wait_before_s=max(0.0, t0 + leg.takeoff_s - vehicle_s))

    # ------------------------------------------------------------------ the leader
    def _lead_after_change(self, v_now: float) -> bool:
        """The leader: re-compose after a vehicle change when due; ``True`` while a change
        holds the normal composition back (this tick is done)."""
        plan = self.plan
        r = recompose_due(
            plan,
            self.statuses,
            self._live(),
            self.cfg.drone_ids,
            mixed_for_s=0.0 if self._mixed_since is None else self.mono_s - self._mixed_since,
        )
        if r.action == "none":
            self._mixed_since = None
            return False
        if r.action == "wait":
            if not r.split:
                self._mixed_since = None
            elif self._mixed_since is None:
                self._mixed_since = self.mono_s
            return True
        self._mixed_since = None
        counts = change_counts(self.statuses)
        who = ", ".join(map(str, r.changed))
        if r.action == "refly":
            extra = {**plan.extra, "changes": counts, "refly": list(r.changed)}
            self.plan = replace(plan, extra=extra)
            self._last_plan = -1e9
            self.say(
                f"drone {self.drone_id} (leader): vehicle change of drone(s) {who}, but the "
                f"drones stand at different nodes ({r.why}): the interrupted legs are flown again"
            )
            return True
        assert r.node_id is not None
        if r.node_id == self.cfg.request.destination_node:
            self.plan = replace(plan, extra={**plan.extra, "changes": counts})
            return False
        try:
            nxt = self.mission.recompose(
                plan, self.drone_id, self.statuses, r.node_id, r.battery_pct, v_now
            )
        except ValueError as exc:
            self.say(f"drone {self.drone_id} (leader): re-composition failed: {exc}")
            self.plan = replace(plan, extra={**plan.extra, "changes": counts})
            return True
        self.plan = replace(nxt, extra={**nxt.extra, "changes": counts, "refly": []})
        self._last_plan = -1e9
        leg = self.plan.legs[-1]
        self.say(
            f"drone {self.drone_id} (leader): vehicle change of drone(s) {who}: the rest of the "
            f"delivery re-composed from node {r.node_id} at {self._clock(v_now)} (batteries "
            f"{', '.join(f'{b:.0f}' for b in r.battery_pct)} %): leg {leg.index + 1} "
            f"{'-'.join(map(str, leg.path))}: {leg.reason}"
        )
        self._statustext(f"D{self.drone_id} re-planned from node {r.node_id}"[:50])
        self._gcs_event(Event.REPLANNED)
        return True
