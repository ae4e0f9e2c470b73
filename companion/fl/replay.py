"""Replay protection that survives restarts: per-boot epochs (pure; no files, time passed in).

Threat model
------------
An attacker on the peer network records authenticated datagrams (it cannot forge them: it
lacks the swarm key) and sends them again later, in particular to a node that has just
restarted and whose in-memory replay window is therefore empty. Every such datagram must be
rejected and counted (``WireStats.stale_epoch``); a restarted *sender* must be heard again.

Design
------
Every datagram carries the sender's 64-bit **epoch** next to its counter. The epoch is
``boot << 16 | generation``:

* ``boot`` (48 bits) changes only when a node starts: ``max(previous boot + 1, Unix s)``,
  written to the node's history directory *before* the first datagram of that boot goes out
  (:func:`begin_boot`; a node whose state was lost still moves forward with the clock);
* ``generation`` (16 bits) is bumped by a running node when it sees that a peer's ``boot``
  advanced (that peer restarted), again persisted before use.

A receiver keeps, per peer, the highest epoch it accepted and persists it *before* accepting
the first datagram of a new epoch (one write per peer and epoch, not per datagram). Within an
epoch the counter must increase (the 64-entry window of :mod:`companion.fl.wire`). On start the
node loads those epochs and **refuses the recorded epoch itself** (it may have accepted any of
its datagrams before the restart, and the window that would say which is gone) and everything
older; only a strictly newer epoch is accepted. The peers learn of the restart from the new
``boot`` in the restarted node's heartbeats and bump their generation, so the restarted node
hears them again within about one heartbeat; a generation bump never triggers another bump
(only a new ``boot`` does), so there is no ping-pong.

This is the IPsec ESP anti-replay window (RFC 4303 §3.4.3) plus a persisted epoch, the remedy
RFC 4303 leaves to re-keying; MAVLink 2 signing does the same with its persisted 48-bit
timestamp ("the timestamp must be stored in persistent storage", MAVLink message-signing
guide).

Limits: a node started without its history directory is a new node and accepts the first
epoch it sees of each peer; datagrams of an epoch that is superseded while still in flight
are dropped (counted as stale) and recovered by the normal NACK/re-send.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol

__all__ = [
    "GEN_BITS",
    "MemoryReplayStore",
    "ReplayState",
    "ReplayStore",
    "begin_boot",
    "boot_of",
    "epoch_of",
]

GEN_BITS = 16
GEN_MASK = (1 << GEN_BITS) - 1
MAX_BOOT = (1 << (64 - GEN_BITS)) - 1


def epoch_of(boot: int, generation: int = 0) -> int:
    """The 64-bit epoch of ``boot`` and ``generation``."""
    return (boot << GEN_BITS) | (generation & GEN_MASK)


def boot_of(epoch: int) -> int:
    """The boot part (upper 48 bits) of an epoch."""
    return epoch >> GEN_BITS


@dataclass(frozen=True, slots=True)
class ReplayState:
    """What must survive a restart.

    Attributes
    ----------
    epoch : int
        This node's current send epoch.
    peers : Mapping[int, int]
        Per peer id the highest epoch accepted from it.
    """

    epoch: int
    peers: Mapping[int, int] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        if not 0 <= self.epoch < 1 << 64 or any(not 0 <= e < 1 << 64 for e in self.peers.values()):
            raise ValueError("epochs must fit in 64 bits")
        object.__setattr__(self, "peers", MappingProxyType(dict(self.peers)))


class ReplayStore(Protocol):
    """Where a node keeps its :class:`ReplayState` (a file live, memory in tests)."""

    def load(self) -> ReplayState | None:
        """The state saved last, ``None`` if there is none."""
        ...

    def save(self, state: ReplayState) -> None:
        """Persist ``state`` durably before returning."""
        ...


class MemoryReplayStore:
    """A :class:`ReplayStore` in memory (tests, the in-memory swarm); counts the writes."""

    def __init__(self, state: ReplayState | None = None) -> None:
        self.state = state
        self.writes = 0

    def load(self) -> ReplayState | None:
        """The state saved last."""
        return self.state

    def save(self, state: ReplayState) -> None:
        """Keep ``state``."""
        self.state = state
        self.writes += 1


def begin_boot(previous: ReplayState | None, wall_s: float) -> ReplayState:
    """The state of a node starting now: a new ``boot``, the peers' epochs kept.

    Parameters
    ----------
    previous : ReplayState or None
        What the last run saved (``None``: first start, or the state was lost).
    wall_s : float
        Unix time now; the new boot is at least its whole seconds, so a node that lost its
        state still starts above the boots it used before (with a sane clock).

    The caller saves the result before the node sends anything.
    """
    last = boot_of(previous.epoch) if previous is not None else 0
    boot = min(MAX_BOOT, max(last + 1, int(wall_s)))
    peers = previous.peers if previous is not None else {}
    return ReplayState(epoch_of(boot), peers)
