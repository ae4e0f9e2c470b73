"""Thin asyncio edge: runs a :class:`~companion.fl.round.RoundNode` over UDP between companions.

API
---
``peer = PeerLink(node, bind=("0.0.0.0", 15001), peers={1: ("10.0.0.1", 15001), ...},
on_event=handler)``

* ``await peer.start()`` / ``await peer.close()`` (or ``async with peer:``);
  ``peer.local_address`` after ``start`` (bind port 0 for an OS-chosen port).
* ``on_event(event)`` for every :data:`~companion.fl.round.RoundEvent` (on the loop).
* ``peer.start_round()``, ``peer.submit_update(weights, n_samples)``,
  ``peer.broadcast_app(payload, tag)``: the node's API with ``now`` = ``loop.time()``, followed
  by a transmit and timer re-arm.
* ``peer.set_peer_address(node_id, (host, port))`` to fill in addresses learned later.

Datagrams are authenticated by the node (HMAC), so the source address is not trusted; a
datagram for a peer without an address is dropped and counted in ``unroutable``. Socket errors
are counted; a closed socket is re-opened on the same address.

For reliability tests and benchmarks, ``impair=Impairment(loss=0.3, dup=0.1, seed=1)`` drops
and duplicates received datagrams (seeded) before the node sees them; counts are in
``peer.impaired_dropped`` / ``peer.impaired_duplicated``.
"""

from __future__ import annotations

import asyncio
import logging
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy.typing as npt

from companion.fl.round import RoundEvent, RoundNode
from companion.io._edge import Addr, DatagramForwarder, LoopEdge, deliver
from companion.io._timer import LoopTimer

__all__ = ["Impairment", "PeerLink"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Impairment:
    """Seeded receive-side loss and duplication (tests and benchmarks only)."""

    loss: float = 0.0
    dup: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (0.0 <= self.loss < 1.0 and 0.0 <= self.dup <= 1.0):
            raise ValueError("loss must be in [0, 1) and dup in [0, 1]")


class PeerLink(LoopEdge[asyncio.DatagramTransport]):
    """UDP transport for one federated node.

    Parameters
    ----------
    node : RoundNode
        The sans-IO round machine.
    bind : (host, port)
        Local address (port 0: OS-chosen).
    peers : mapping of node id to (host, port)
        Where each other node listens.
    on_event : callable
        Receives every round event.
    """

    _log = log

    def __init__(
        self,
        node: RoundNode,
        bind: Addr,
        peers: Mapping[int, Addr],
        on_event: Callable[[RoundEvent], None],
        *,
        reopen_s: float = 1.0,
        impair: Impairment | None = None,
    ) -> None:
        super().__init__()
        self.node = node
        self.impair = impair
        self._rng = random.Random(impair.seed if impair is not None else 0)
        self.impaired_dropped = 0
        self.impaired_duplicated = 0
        self.bind = bind
        self.peers: dict[int, Addr] = dict(peers)
        self.on_event = on_event
        self.reopen_s = reopen_s
        self.unroutable = 0
        self.local_address: Addr | None = None

    async def start(self) -> None:
        """Bind the socket and start the node's timers."""
        self._loop = asyncio.get_running_loop()
        self._timer = LoopTimer(self._loop, self._pump)
        await self._open()
        self._pump()

    async def _open(self) -> None:
        assert self._loop is not None
        transport, _ = await self._loop.create_datagram_endpoint(
            lambda: DatagramForwarder(
                lambda data, addr: self._on_datagram(data),
                self._on_error,
                self._on_lost,
            ),
            local_addr=self.bind,
        )
        self._transport = transport
        sock = transport.get_extra_info("sockname")
        self.local_address = (str(sock[0]), int(sock[1]))
        self.bind = self.local_address  # re-open on the same port

    @property
    def reopen_delay_s(self) -> float:
        """Delay between re-open attempts (``reopen_s``)."""
        return self.reopen_s

    def _label(self) -> str:
        return f"peer socket {self.bind}"

    def set_peer_address(self, node_id: int, addr: Addr) -> None:
        """Set where ``node_id`` listens."""
        self.peers[node_id] = addr

    # ------------------------------------------------------------------ plumbing
    def _dispatch(self, events: Sequence[RoundEvent]) -> None:
        for ev in events:
            deliver(self.on_event, ev, log, "round event")

    def _pump(self) -> None:
        if self._closing or self._loop is None:
            return
        self._dispatch(self.node.handle_timer(self._now()))
        out = self.node.datagrams_to_send(self._now())
        t = self._transport
        for dest, data in out:
            addr = self.peers.get(dest)
            if addr is None or t is None:
                self.unroutable += 1
                continue
            try:
                t.sendto(data, addr)
            except OSError:
                self.socket_errors += 1
        assert self._timer is not None
        self._timer.arm(self.node.get_timer())

    def _on_datagram(self, data: bytes) -> None:
        if self._closing:
            return
        copies = 1
        if self.impair is not None:
            if self._rng.random() < self.impair.loss:
                self.impaired_dropped += 1
                return
            if self._rng.random() < self.impair.dup:
                self.impaired_duplicated += 1
                copies = 2
        for _ in range(copies):
            self._dispatch(self.node.receive(data, self._now()))
        self._pump()

    # ------------------------------------------------------------------ API
    def start_round(self) -> int:
        """Leader: start a round now (see :meth:`RoundNode.start_round`)."""
        r = self.node.start_round(self._now())
        self._pump()
        return r

    def submit_update(
        self,
        weights: Sequence[npt.ArrayLike],
        n_samples: int,
        *,
        round_no: int | None = None,
    ) -> bool:
        """Answer the pending training request (see :meth:`RoundNode.submit_update`)."""
        ok = self.node.submit_update(weights, n_samples, self._now(), round_no=round_no)
        self._pump()
        return ok

    def broadcast_app(self, payload: bytes, tag: int = 0) -> None:
        """Send an application payload to every peer."""
        self.node.broadcast_app(payload, self._now(), tag)
        self._pump()
