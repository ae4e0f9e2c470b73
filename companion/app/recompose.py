"""When the leader re-composes the rest of the delivery after a vehicle change (pure).

A vehicle that rebooted, was replaced by a fresh one (``sitl-mock`` restarted: fully charged,
at its start node, ``time_boot_ms`` from 0) or was disarmed in flight no longer matches the
plan's state (the node the swarm is at, the batteries, the time), which the leader would
otherwise compose the next leg from (:class:`~companion.app.mission.MissionLeader` uses the
*planned* arrival, battery and node time). Every companion counts its vehicle changes in its
status (:attr:`~companion.app.protocol.Status.changes`) and tells the node it stands at
(``at_node``); the plan records the counts it was composed with (``extra["changes"]``).

:func:`recompose_due` decides, at each leader tick, from the statuses:

* ``none``: no change the plan has not accounted for;
* ``wait``: a change, but some drone not lost is not yet on the ground, ready (charged, its
  vehicle ready) and at a node, with a fresh status;
* ``compose``: every drone not lost stands ready at the same node: the leader composes the rest
  from there, at the time now, with the drones' batteries (the same composer, the same
  :meth:`~companion.core.compose.Composer.next_leg` call as at every node:
  :meth:`~companion.app.mission.MissionLeader.recompose`);
* ``refly``: the swarm is split for :data:`SETTLE_S`: the drones stand at different nodes (one
  drone's vehicle was replaced elsewhere), or the unchanged drones fly on while the changed
  ones stand: the swarm cannot leave from one node, so the drones whose leg was interrupted
  fly it again from where they are (the behaviour before re-composition) and the plan goes on
  from its state (left out: a regrouping leg for a drone alone at another node).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

from companion.app.protocol import Plan, Status

__all__ = ["SETTLE_S", "Recompose", "change_counts", "recompose_due"]

SETTLE_S: Final = 5.0
"""Monotonic seconds the drones must stand at different nodes before the interrupted legs are
flown again (the companions see a swarm-wide restart a little apart)."""


@dataclass(frozen=True)
class Recompose:
    """The leader's decision (see the module notes).

    Attributes
    ----------
    action : str
        ``"none"``, ``"wait"``, ``"compose"`` or ``"refly"``.
    node_id : int | None
        The node to compose from (``compose``).
    battery_pct : tuple[float, ...]
        The drones' batteries in ``drone_ids`` order (``compose``; lost drones 100).
    changed : tuple[int, ...]
        The drones with a change the plan has not accounted for.
    why : str
        What is waited for (``wait``), or where the drones are (``refly``).
    split : bool
        The drones stand at different nodes, or some fly on while the changed ones stand.
    """

    action: str
    node_id: int | None = None
    battery_pct: tuple[float, ...] = ()
    changed: tuple[int, ...] = ()
    why: str = ""
    split: bool = False


def change_counts(statuses: Mapping[int, Status]) -> dict[str, int]:
    """The vehicle-change counts of ``statuses`` as the plan records them (``extra["changes"]``).

    Examples
    --------
    >>> s = Status(2, 1, "landed", 100.0, True, 10.0, changes=1)
    >>> change_counts({2: s})
    {'2': 1}
    """
    return {str(d): s.changes for d, s in sorted(statuses.items())}


def recompose_due(
    plan: Plan,
    statuses: Mapping[int, Status],
    fresh: Sequence[int],
    drone_ids: Sequence[int],
    *,
    mixed_for_s: float = 0.0,
) -> Recompose:
    """The leader's decision at one tick (see the module notes).

    Parameters
    ----------
    plan : Plan
        The leader's plan (its ``extra["changes"]`` and ``lost``).
    statuses : mapping
        The latest status of each drone.
    fresh : sequence of int
        Drones whose status is fresh.
    drone_ids : sequence of int
        The swarm.
    mixed_for_s : float
        How long (monotonic s) the drones have stood ready at different nodes.

    Examples
    --------
    >>> from companion.app.protocol import Plan, PlannedLeg
    >>> leg = PlannedLeg(0, (0, 18, 118), ((100.0, 29.0),), 0.0, "maintain", "", 149.0)
    >>> p = Plan(1, (leg,), 0, 0.0, (100.0, 100.0), (0,), (), 25.0, extra={"changes": {}})
    >>> st = {d: Status(d, 1, "landed", 100.0, True, 300.0, at_node=0, changes=1) for d in (1, 2)}
    >>> r = recompose_due(p, st, [1, 2], [1, 2])
    >>> r.action, r.node_id, r.changed
    ('compose', 0, (1, 2))
    """
    if not plan.legs or plan.done:
        return Recompose("none")
    raw = plan.extra.get("changes", {})
    recorded = raw if isinstance(raw, dict) else {}
    members = [d for d in drone_ids if d not in plan.lost]
    changed = tuple(
        d for d in members if d in statuses and statuses[d].changes > int(recorded.get(str(d), 0))
    )
    if not changed:
        return Recompose("none")
    nodes: dict[int, list[int]] = {}
    flying: list[int] = []
    for d in members:
        s = statuses.get(d)
        if s is None or d not in fresh or not s.link_up:
            return Recompose("wait", changed=changed, why=f"drone {d}: no fresh status")
        if d not in changed and s.phase not in ("idle", "landed"):
            flying.append(d)  # flies on: the swarm is split
            continue
        if s.phase not in ("idle", "landed") or s.at_node is None or not s.ready:
            return Recompose("wait", changed=changed, why=f"drone {d}: not ready at a node")
        nodes.setdefault(s.at_node, []).append(d)
    if len(nodes) == 1 and not flying:
        node = next(iter(nodes))
        battery = tuple(
            min(100.0, max(0.0, statuses[d].battery_pct)) if d in statuses else 100.0
            for d in drone_ids
        )
        return Recompose("compose", node, battery, changed)
    where = "; ".join(f"node {n}: drones {', '.join(map(str, ds))}" for n, ds in nodes.items())
    if flying:
        where += f"; flying: drones {', '.join(map(str, flying))}"
    action = "wait" if mixed_for_s < SETTLE_S else "refly"
    return Recompose(action, changed=changed, why=where, split=True)
