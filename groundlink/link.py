"""MAVLink connection strings and the thin asyncio byte transports behind them.

Connection strings are parsed by :func:`companion.mavlink.connection.parse_endpoint` (the project's
one grammar: MAVProxy and MAVSDK forms, re-exported here). This edge opens ``udpin`` (listen for
UDP datagrams; port 0: any free port), ``udpout`` (send UDP datagrams; replies are received too),
``tcp`` (connect to a TCP server), ``tcpin`` (accept TCP clients) and ``serial`` (a flight
controller's USB port or a telemetry radio, through pyserial as the companion opens it:
:mod:`companion.io.serial_port`; a device that goes away is logged once and not re-opened, so
``record``/``monitor`` then stop receiving). :func:`open_link` is the asyncio edge.

A link remembers the address every (system, component) was heard from (:meth:`Link.note_system`,
called by whoever parses the chunks), so a ground command goes to that vehicle's autopilot only
(:meth:`Link.send_to_system`), as QGroundControl and MAVProxy do on a shared UDP port. (A
drone's companion, component 191, talks to the ground from its own socket: commands for the
autopilot must not go there.) Given the time, an address is kept while its system was heard
from it within :data:`HOLD_S`: frames of that (system, component) from another address
meanwhile are counted in ``Link.conflicts`` and do not redirect RTL/LAND (a spoofer or another
swarm's vehicle with the same id; the companion's vehicle link locks the same way,
docs/link_security.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from typing import Final

from companion.io.serial_port import SerialChannel, open_serial
from companion.mavlink.connection import Endpoint, EndpointError, parse_endpoint

__all__ = ["Endpoint", "EndpointError", "Link", "open_link", "parse_endpoint"]

QUEUE_LIMIT: Final = 100_000
HOLD_S: Final = 3.0
"""A system's address is kept while it was heard from it this recently (the link-loss time)."""
RECV_BUFFER_BYTES: Final = 4 * 1024 * 1024


class Link:
    """An open byte link: :meth:`recv` incoming chunks, :meth:`send` outgoing ones.

    Incoming chunks are queued (at most :data:`QUEUE_LIMIT`; beyond that they are dropped and
    counted in ``dropped``). After :meth:`recv`, ``last_source`` is the address the chunk came
    from (UDP: the sender's (host, port); TCP: the peer's).
    """

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.local_address: tuple[str, int] = ("", 0)
        self.dropped = 0
        self.sent_bytes = 0
        self._queue: asyncio.Queue[tuple[bytes, tuple[str, int] | None]] = asyncio.Queue()
        self.last_source: tuple[str, int] | None = None
        self._systems: dict[tuple[int, int], tuple[str, int]] = {}
        self._heard_s: dict[tuple[int, int], float] = {}
        self.conflicts: dict[tuple[int, int], int] = {}
        """Per (system, component): frames from another address while its own was fresh."""
        self._udp: asyncio.DatagramTransport | None = None
        self._peer: tuple[str, int] | None = None
        self._writers: list[asyncio.StreamWriter] = []
        self._server: asyncio.Server | None = None
        self._serial: SerialChannel | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    def _push(self, data: bytes, source: tuple[str, int] | None = None) -> None:
        if self._queue.qsize() >= QUEUE_LIMIT:
            self.dropped += 1
            return
        self._queue.put_nowait((data, source))

    async def recv(self, timeout_s: float | None = None) -> bytes | None:
        """The next incoming chunk, or ``None`` after ``timeout_s`` seconds."""
        if not self._queue.empty():
            data, self.last_source = self._queue.get_nowait()
            return data
        try:
            data, self.last_source = await asyncio.wait_for(self._queue.get(), timeout_s)
        except TimeoutError:
            return None
        return data

    def note_system(
        self,
        sysid: int,
        compid: int,
        source: tuple[str, int] | None,
        now_s: float | None = None,
    ) -> None:
        """Remember that (``sysid``, ``compid``) was heard from ``source``. Without ``now_s``
        the latest wins; with it, the known address is kept while it was heard within
        :data:`HOLD_S` (another address meanwhile is counted in :attr:`conflicts`)."""
        if source is None:
            return
        key = (sysid, compid)
        known = self._systems.get(key)
        fresh = now_s is not None and now_s - self._heard_s.get(key, float("-inf")) < HOLD_S
        if fresh and known is not None and known != source:
            if len(self.conflicts) < 1024 or key in self.conflicts:
                self.conflicts[key] = self.conflicts.get(key, 0) + 1
            return
        self._systems[key] = source
        if now_s is not None:
            self._heard_s[key] = now_s

    def address_of(self, sysid: int, compid: int = 1) -> tuple[str, int] | None:
        """Where (``sysid``, ``compid``) was last heard from; without that component, where
        another component of ``sysid`` was (``None``: the system has not been heard)."""
        addr = self._systems.get((sysid, compid))
        if addr is not None:
            return addr
        others = [a for (s, _), a in self._systems.items() if s == sysid]
        return others[-1] if others else None

    def send_to_system(self, sysid: int, data: bytes, compid: int = 1) -> bool:
        """Send ``data`` to where (``sysid``, ``compid``) was heard from; ``False`` if unknown.

        On ``udpout`` and TCP links, where there is one peer per socket, this is :meth:`send`
        (TCP: to the connection the system was heard on, when known).
        """
        addr = self.address_of(sysid, compid)
        if self._udp is not None and self.endpoint.scheme == "udpin":
            if addr is None:
                return False
            self._udp.sendto(data, addr)
            self.sent_bytes += len(data)
            return True
        if self._udp is None and addr is not None:
            for writer in self._writers:
                if not writer.is_closing() and _peer(writer) == addr:
                    writer.write(data)
                    self.sent_bytes += len(data)
                    return True
        self.send(data)
        return True

    def send(self, data: bytes) -> None:
        """Send ``data`` to the peer(s); silently nothing if no peer is known yet."""
        if self._serial is not None:
            self._serial.write_frames([data])
            self.sent_bytes += len(data)
            return
        if self._udp is not None:
            if self.endpoint.scheme == "udpout":
                self._udp.sendto(data)
            elif self._peer is not None:
                self._udp.sendto(data, self._peer)
            else:
                return
            self.sent_bytes += len(data)
            return
        for writer in list(self._writers):
            if writer.is_closing():
                self._writers.remove(writer)
                continue
            writer.write(data)
            self.sent_bytes += len(data)

    async def drain(self) -> None:
        """Wait until TCP buffers are flushed (no-op for UDP)."""
        for writer in list(self._writers):
            with contextlib.suppress(ConnectionError):
                await writer.drain()

    async def close(self) -> None:
        """Close sockets and reader tasks."""
        if self._udp is not None:
            self._udp.close()
        if self._serial is not None:
            self._serial.close()
        for task in list(self._tasks):
            task.cancel()
        for writer in self._writers:
            writer.close()
        if self._server is not None:
            self._server.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task

    async def _reader(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = _peer(writer)
        try:
            while True:
                chunk = await reader.read(65536)
                if not chunk:
                    break
                self._push(chunk, peer)
        except ConnectionError:
            pass
        finally:
            writer.close()

    def _spawn(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writers.append(writer)
        task = asyncio.get_running_loop().create_task(self._reader(reader, writer))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)


def _peer(writer: asyncio.StreamWriter) -> tuple[str, int] | None:
    info = writer.get_extra_info("peername")
    if not info:
        return None
    return (str(info[0]), int(info[1]))


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, link: Link) -> None:
        self.link = link

    def datagram_received(self, data: bytes, addr: tuple[str | object, int]) -> None:
        source = (str(addr[0]), int(addr[1]))
        if self.link.endpoint.scheme == "udpin":
            self.link._peer = source
        self.link._push(data, source)

    def error_received(self, exc: Exception) -> None:  # e.g. ICMP port unreachable
        self.link.dropped += 1


async def open_link(endpoint: Endpoint) -> Link:
    """Open ``endpoint``; ``link.local_address`` holds the bound address (useful with port 0).

    Raises
    ------
    OSError
        If the socket cannot be opened (port in use, host unknown, connection refused), or
        :class:`~companion.io.serial_port.SerialPortError` (one line: not found, permission
        denied and the dialout group, busy) for a serial device.
    """
    loop = asyncio.get_running_loop()
    link = Link(endpoint)
    if endpoint.scheme == "serial":
        port = open_serial(endpoint.device, endpoint.baud)

        def lost(reason: str) -> None:
            logging.getLogger("groundlink").warning("serial link %s lost: %s", endpoint, reason)

        link._serial = SerialChannel.from_port(loop, port, link._push, lost)
        link.local_address = (endpoint.device, endpoint.baud)
        return link
    if endpoint.scheme == "udpin":
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(link), local_addr=(endpoint.host, endpoint.port)
        )
        link._udp = transport
        sock_obj = transport.get_extra_info("socket")
        if sock_obj is not None:
            with contextlib.suppress(OSError):  # best effort: the kernel may cap it
                sock_obj.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER_BYTES)
    elif endpoint.scheme == "udpout":
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(link), remote_addr=(endpoint.host, endpoint.port)
        )
        link._udp = transport
    elif endpoint.scheme == "tcp":
        reader, writer = await asyncio.open_connection(endpoint.host, endpoint.port)
        link._spawn(reader, writer)
        sock = writer.get_extra_info("sockname")
        link.local_address = (str(sock[0]), int(sock[1]))
        return link
    else:
        server = await asyncio.start_server(link._spawn, endpoint.host, endpoint.port)
        link._server = server
        sock = server.sockets[0].getsockname()
        link.local_address = (str(sock[0]), int(sock[1]))
        return link
    sock = transport.get_extra_info("sockname")
    link.local_address = (str(sock[0]), int(sock[1]))
    return link
