"""When the swarm may leave a node and when the mission is complete; lost drones (pure).

The leader composes the next leg (or declares the mission complete) only when **every** drone
of the swarm has landed at the current leg's end. A drone counts as landed when a status of it
said so (statuses are authenticated; a reported landing is a fact); a drone whose companion is
silent is *not* landed, and it is *waited for*:

* **silent** (no status for :data:`companion.app.core.PEER_STALE_S`, yet less than
  ``swarm.peer_lost_s``): the leader waits; the drone blocks the next leg and the completion
  (its vehicle may well be airborne: a companion killed mid-leg, restarted, resumes the leg);
* **lost** (silent for ``swarm.peer_lost_s`` of monotonic time, counted from its last status,
  or from this companion's start for a drone not heard since): the leader says so (a log line,
  STATUSTEXT, the ground-station event ``DRONE_LOST`` with ``LOST`` = its id), records it in
  the plan (:attr:`companion.app.protocol.Plan.lost`, so that a new leader inherits it) and
  the live drones go on without it: the next legs are composed and flown by the others; the
  lost drone's packages count as undelivered and the delivery is **partial**;
* **rejoined** (a lost drone's status arrives again, e.g. its companion restarted): it leaves
  the lost set (``DRONE_REJOINED``) and is waited for again; its companion resumes the plan's
  current leg from where its vehicle is.

A drone that reported its landing at the destination is never declared lost (it delivered).

Terms (the paper, section III.A, :mod:`companion.core.taxonomy`): a failure of a subset of the
swarm is a *partial failure*, "the rest of the swarm members will need to accommodate". A lost
drone is such a failure of a subset (whether it is hard — the drone ceased to operate — is
unknown to the swarm: only its companion is silent), so the delivery outcome is ``partial``
and never "landed"; ``omega`` (ω) is the paper's threshold of soft-failing drones beyond which
the swarm failure is *complete*; the report gives the lost drones and
:func:`companion.core.taxonomy.classify_swarm` of the known failures beside it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from companion.app.protocol import Plan, Status

__all__ = [
    "DELIVERY_COMPLETE",
    "DELIVERY_PARTIAL",
    "PeerLost",
    "PeerRejoined",
    "PeerWatch",
    "delivery_outcome",
    "leg_progress",
]

DELIVERY_COMPLETE = "complete"
"""Every drone landed at the destination."""
DELIVERY_PARTIAL = "partial"
"""Some drones were lost: their packages are undelivered (the paper's partial failure)."""


@dataclass(frozen=True, slots=True)
class PeerLost:
    """``drone_id``'s companion has been silent for ``silent_s`` (monotonic s): lost."""

    drone_id: int
    silent_s: float


@dataclass(frozen=True, slots=True)
class PeerRejoined:
    """A lost drone's status arrived again after ``silent_s`` of silence."""

    drone_id: int
    silent_s: float


class PeerWatch:
    """Which drones are silent and which are lost (see the module notes).

    Parameters
    ----------
    drone_ids : sequence of int
        Every drone of the swarm.
    self_id : int
        This drone (never lost to itself).
    lost_after_s : float
        ``swarm.peer_lost_s``: silence (monotonic s) after which a drone is lost.
    stale_after_s : float
        Silence after which a drone is no longer *live* (its status is not fresh).

    Examples
    --------
    >>> w = PeerWatch((1, 2), 1, lost_after_s=60.0, stale_after_s=4.0)
    >>> w.update({1: 0.0, 2: 0.0}, 0.0)
    []
    >>> w.update({1: 70.0, 2: 5.0}, 70.0)
    [PeerLost(drone_id=2, silent_s=65.0)]
    >>> w.update({1: 80.0, 2: 80.0}, 80.0)
    [PeerRejoined(drone_id=2, silent_s=75.0)]
    """

    def __init__(
        self,
        drone_ids: Sequence[int],
        self_id: int,
        *,
        lost_after_s: float,
        stale_after_s: float,
    ) -> None:
        if not lost_after_s > stale_after_s:
            raise ValueError(
                f"lost_after_s ({lost_after_s:g}) must exceed stale_after_s ({stale_after_s:g})"
            )
        self.drone_ids = tuple(drone_ids)
        self.self_id = self_id
        self.lost_after_s = lost_after_s
        self.stale_after_s = stale_after_s
        self.lost: set[int] = set()
        """The drones lost now."""
        self.log: list[dict[str, Any]] = []
        """Every loss and rejoin: ``{"drone", "event", "silent_s", "mono_s"}`` (the report)."""
        self._start_s: float | None = None
        self._silent_since: dict[int, float] = {}

    def silent_s(self, drone_id: int, status_mono: Mapping[int, float], mono_s: float) -> float:
        """Seconds since ``drone_id``'s last status (or since this watch started)."""
        start = self._start_s if self._start_s is not None else mono_s
        return max(0.0, mono_s - status_mono.get(drone_id, start))

    def fresh(self, drone_id: int, status_mono: Mapping[int, float], mono_s: float) -> bool:
        """Whether ``drone_id``'s status is younger than ``stale_after_s``."""
        if drone_id not in status_mono:
            return False
        return mono_s - status_mono[drone_id] < self.stale_after_s

    def adopt(self, lost: Sequence[int]) -> None:
        """Drones the leader's plan says are lost (a new leader inherits them); a drone heard
        since is found again by the next :meth:`update`."""
        self.lost.update(d for d in lost if d != self.self_id and d in self.drone_ids)

    def update(
        self,
        status_mono: Mapping[int, float],
        mono_s: float,
        *,
        settled: Sequence[int] = (),
    ) -> list[PeerLost | PeerRejoined]:
        """The losses and rejoins at ``mono_s`` (``settled``: drones never to be declared lost,
        those that reported their landing at the destination)."""
        if self._start_s is None:
            self._start_s = mono_s
        out: list[PeerLost | PeerRejoined] = []
        for d in self.drone_ids:
            if d == self.self_id:
                continue
            silent = self.silent_s(d, status_mono, mono_s)
            if d in self.lost:
                if silent < self.stale_after_s:
                    self.lost.discard(d)
                    was = self._silent_since.pop(d, None)
                    gap = mono_s - was if was is not None else silent
                    out.append(PeerRejoined(d, gap))
                continue
            if silent >= self.lost_after_s and d not in settled:
                self.lost.add(d)
                self._silent_since[d] = mono_s - silent
                out.append(PeerLost(d, silent))
        for ev in out:
            kind = "lost" if isinstance(ev, PeerLost) else "rejoined"
            self.log.append(
                {"drone": ev.drone_id, "event": kind, "silent_s": ev.silent_s, "mono_s": mono_s}
            )
        return out


@dataclass(frozen=True, slots=True)
class LegProgress:
    """Where the swarm stands at the end of the current leg (for the leader's decision).

    ``landed``: every drone not lost has landed at the leg's end; ``ready``: ... and every
    one of them can depart (fresh and ready, or at the destination); ``waiting_for``: the
    drones that block (not landed, or silent).
    """

    landed: bool
    ready: bool
    waiting_for: tuple[int, ...]


def leg_progress(
    plan: Plan,
    statuses: Mapping[int, Status],
    fresh: Sequence[int],
    lost: Sequence[int],
    drone_ids: Sequence[int],
    *,
    at_destination: bool,
) -> LegProgress:
    """Whether every drone of ``drone_ids`` not in ``lost`` has landed at the end of the
    plan's current leg (``len(plan.legs)`` legs done) and whether they can depart.

    A drone never heard of blocks; a landing reported in a status counts even when that status
    is old; departing needs a fresh, ready status (at the destination a landing is enough:
    nothing departs from there).
    """
    k = len(plan.legs)
    landed = True
    ready = True
    waiting: list[int] = []
    for d in drone_ids:
        if d in lost:
            continue
        s = statuses.get(d)
        if s is None or s.legs_done < k:
            landed = ready = False
            waiting.append(d)
        elif not at_destination and not (d in fresh and s.ready):
            ready = False
            if d not in fresh:
                waiting.append(d)
    return LegProgress(landed, ready, tuple(waiting))


def delivery_outcome(plan: Plan) -> str:
    """``"complete"`` or ``"partial"`` (some drones lost) for a done plan; ``""`` before."""
    if not plan.done:
        return ""
    return DELIVERY_PARTIAL if plan.lost else DELIVERY_COMPLETE
