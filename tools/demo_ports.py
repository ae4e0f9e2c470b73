"""The demo's port choice: a block of UDP ports that can be bound *and* that nobody sends to.

A port that binds may still be another swarm's: its vehicles keep sending to the companion port
they were given, and a companion that binds it would take those vehicles' telemetry for its own
(the vehicle lock, :mod:`companion.link.lock`, keeps the first one heard, which may be the other
swarm's). So each candidate block is bound whole and listened to for :data:`LISTEN_S` of wall
time; a block where any port cannot be bound, or where a datagram arrives, is skipped (and the
reason said), and the next offset is tried.
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from collections.abc import Callable, Sequence
from typing import Final

from tools._cli import ToolError

__all__ = ["GCS_PORT", "LISTEN_S", "OFFSETS", "PEER_BASE", "VEHICLE_BASE", "choose_offset"]

VEHICLE_BASE: Final = 14540
PEER_BASE: Final = 15540
GCS_PORT: Final = 14550
OFFSETS: Final = (0, 1000, 2000, 3000, 4000, 5000)
LISTEN_S: Final = 0.3
"""Wall seconds each candidate block is listened to before it is used."""


def block_ports(n: int, offset: int) -> list[int]:
    """The vehicle, peer and ground-station ports of ``n`` drones at ``offset``."""
    ports = [VEHICLE_BASE + offset + i for i in range(n)] + [
        PEER_BASE + offset + i for i in range(n)
    ]
    ports.append(GCS_PORT + offset)
    return ports


def probe_ports(ports: Sequence[int], listen_s: float) -> tuple[list[int], dict[int, str]]:
    """Bind every port on 127.0.0.1 and listen ``listen_s``; returns (ports that could not be
    bound, ``{port: "host:port"}`` of the ports a datagram arrived on and its sender)."""
    socks: dict[int, socket.socket] = {}
    taken: list[int] = []
    heard: dict[int, str] = {}
    try:
        for p in ports:
            if not 0 < p < 65536:
                taken.append(p)
                continue
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                s.bind(("127.0.0.1", p))
            except OSError:
                s.close()
                taken.append(p)
                continue
            s.setblocking(False)
            socks[p] = s
        if taken:
            return taken, heard
        end = time.monotonic() + listen_s
        by_fd = {s.fileno(): p for p, s in socks.items()}
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select(list(socks.values()), [], [], left)
            for s in ready:
                with contextlib.suppress(OSError):
                    _, addr = s.recvfrom(65536)
                    heard.setdefault(by_fd[s.fileno()], f"{addr[0]}:{addr[1]}")
            if heard:
                break
    finally:
        for s in socks.values():
            s.close()
    return taken, heard


def choose_offset(
    n: int,
    forced: int | None,
    *,
    listen_s: float = LISTEN_S,
    say: Callable[[str], None] | None = None,
    offsets: Sequence[int] = OFFSETS,
) -> int:
    """A port offset whose vehicle, peer and GCS ports are all free and silent.

    Parameters
    ----------
    n : int
        Drones (one vehicle and one peer port each).
    forced : int or None
        ``--port-offset``: only that one is tried.
    listen_s : float
        Wall seconds each block is listened to.
    say : callable, optional
        Told why a block was skipped.
    offsets : sequence of int
        Candidates, in order.

    Raises
    ------
    ToolError
        No candidate block is free and silent (one line naming the ports).
    """
    tell = say or (lambda _s: None)
    candidates = [forced] if forced is not None else list(offsets)
    heard_any = False
    for off in candidates:
        taken, heard = probe_ports(block_ports(n, off), listen_s)
        if taken:
            continue
        if heard:
            port, sender = next(iter(heard.items()))
            heard_any = True
            tell(
                f"port offset {off} skipped: UDP port {port} is receiving datagrams (from "
                f"{sender}: another swarm's vehicle?)"
            )
            continue
        return off
    what = "in use or receiving datagrams" if heard_any else "in use"
    raise ToolError(
        f"UDP ports {VEHICLE_BASE}+, {PEER_BASE}+ and {GCS_PORT} (and the alternatives tried) are"
        f" {what} on 127.0.0.1; stop the other swarm or pass --port-offset"
    )
