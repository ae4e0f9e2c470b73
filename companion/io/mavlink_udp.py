"""Thin asyncio edge: runs a :class:`~companion.link.codec.MavlinkEndpoint` over UDP, TCP or a
serial port.

API
---
``link = MavlinkLink(EndpointConfig(vehicle_sysid=1), "udpin:0.0.0.0:14540", on_event)``

* ``await link.start()`` / ``await link.close()`` (or ``async with link:``).
* ``on_event(event)`` is called (synchronously, on the loop) for every
  :data:`~companion.link.codec.LinkEvent`.
* ``link.send_command(spec, supersede=False) -> int`` fire-and-forget (events report the
  outcome); ``await link.command(spec)`` waits and returns the
  :class:`~companion.link.commands.CommandAccepted` or raises
  :class:`~companion.link.commands.CommandFailedError`.
* ``link.send_message(msg)``, ``link.send_named_value_float(name, value)``,
  ``link.send_statustext(text)``.
* ``link.local_address`` (after ``start``), ``link.endpoint`` (the core, for stats/health).

Transports: ``udpin`` binds and sends only to the vehicle the endpoint is locked to
(:mod:`companion.link.lock`: the address of the first autopilot HEARTBEAT, kept until the link
is lost; nothing is sent before the first lock), not to "whoever spoke last" as ``mavutil``
does, so a second sender of the vehicle's system id cannot take the commands; ``udpout``
sends to the given address (the companion speaks first: its 1 Hz HEARTBEAT starts at ``start``,
before anything is heard, which is what a router's UDP server endpoint needs to learn where we
are); ``tcp`` connects as a client; ``serial`` (``serial:/dev/ttyAMA0:921600``, MAVProxy's
``/dev/ttyUSB0,57600``) opens the device with pyserial, non-blocking and exclusive, at the
endpoint's baud (:mod:`companion.io.serial_port`). ``tcpin`` is refused with a one-line error.

The clock is ``loop.time()``; with a signing key the Unix epoch offset is filled in at
``start``. Reconnecting is automatic: a UDP socket that dies is re-created; a TCP connection that
drops, or a serial device that goes away (USB unplugged: a read error or end of file), is closed
and re-opened every ``reconnect_s``, with one log line per change of state (lost, still failing
for a new reason, re-opened). A serial device or TCP server that is not there at ``start`` is
waited for the same way; a serial device we may not open (permission, busy, not a tty) raises
:class:`~companion.io.serial_port.SerialPortError` at ``start``. The core meanwhile declares the
link lost after 3 s and recovers (with the gap recorded) when heartbeats return.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

from companion.io._edge import Addr, DatagramForwarder, LoopEdge, deliver
from companion.io._timer import LoopTimer
from companion.io.serial_port import SerialChannel, SerialPortError, open_serial
from companion.link.codec import EndpointConfig, LinkEvent, MavlinkEndpoint
from companion.link.commands import (
    CommandAccepted,
    CommandFailed,
    CommandFailedError,
    CommandSpec,
)
from companion.link.setpoints import PositionTarget
from companion.mavlink.connection import Endpoint, EndpointError, parse_endpoint

__all__ = ["MavlinkLink"]

log = logging.getLogger(__name__)


class _Tcp(asyncio.Protocol):
    def __init__(self, owner: MavlinkLink) -> None:
        self.owner = owner

    def data_received(self, data: bytes) -> None:
        self.owner._on_bytes(data, None, datagram=False)

    def connection_lost(self, exc: Exception | None) -> None:
        self.owner._on_stream_lost(f"connection closed: {exc}" if exc else "connection closed")


class MavlinkLink(LoopEdge[asyncio.BaseTransport]):
    """The vehicle link edge.

    Parameters
    ----------
    config : EndpointConfig
        Core settings.
    where : Endpoint or str
        Connection string (``udpin:``, ``udpout:``, ``tcp:``, ``serial:``, ``/dev/X,BAUD``).
    on_event : callable
        Receives every link event.
    reconnect_s : float
        Delay between reconnection attempts.
    """

    _log = log

    def __init__(
        self,
        config: EndpointConfig,
        where: Endpoint | str,
        on_event: Callable[[LinkEvent], None],
        *,
        reconnect_s: float = 1.0,
    ) -> None:
        super().__init__()
        self.where = parse_endpoint(where) if isinstance(where, str) else where
        if self.where.scheme == "tcpin":
            raise EndpointError(
                "tcpin (listening TCP) is not supported by the vehicle link "
                "(use udpin, udpout, tcp or serial)"
            )
        self.config = config
        self.endpoint = MavlinkEndpoint(config)
        self.on_event = on_event
        self.reconnect_s = reconnect_s
        self.reconnects = 0
        self.dropped_frames_out = 0
        """Frames a serial device could not take (its bounded write buffer was full)."""
        self.unsent_frames = 0
        """Frames a ``udpin`` link had nobody to send to (no vehicle locked yet)."""
        self._waiters: dict[int, asyncio.Future[CommandAccepted]] = {}
        self.local_address: Addr | None = None

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> None:
        """Open the socket or device (a TCP server or serial device that is not there yet is
        retried in the background).

        Raises
        ------
        SerialPortError
            A serial device that may not be opened (permission denied, busy, not a tty).
        OSError
            A UDP socket that cannot be bound or connected.
        """
        self._loop = asyncio.get_running_loop()
        if self.config.sign_key_hex and self.config.signing_epoch_unix_s == 0.0:
            self.config = dataclasses.replace(
                self.config, signing_epoch_unix_s=time.time() - self._loop.time()
            )
            self.endpoint = MavlinkEndpoint(self.config)
        self._timer = LoopTimer(self._loop, self._on_timer)
        try:
            await self._open()
        except SerialPortError as exc:
            if not exc.not_found:
                raise
            log.warning("%s: %s; retrying every %g s", self._label(), exc, self.reconnect_s)
            self._last_reopen_error = str(exc)
            self._schedule_reopen()
        except OSError:
            if self.where.scheme != "tcp":
                raise
            self._schedule_reopen()
        self._pump()

    async def _open(self) -> None:
        loop = self._loop
        assert loop is not None
        w = self.where
        transport: asyncio.BaseTransport
        if w.scheme == "udpin":
            transport, _ = await loop.create_datagram_endpoint(
                self._udp_protocol, local_addr=(w.host, w.port)
            )
        elif w.scheme == "serial":
            port = open_serial(w.device, w.baud)
            transport = SerialChannel.from_port(
                loop,
                port,
                lambda data: self._on_bytes(data, None, datagram=False),
                self._on_stream_lost,
            )
            self.endpoint.reset_stream()
        elif w.scheme == "udpout":
            transport, _ = await loop.create_datagram_endpoint(
                self._udp_protocol, remote_addr=(w.host, w.port)
            )
        else:
            transport, _ = await loop.create_connection(lambda: _Tcp(self), w.host, w.port)
            self.endpoint.reset_stream()
        self._transport = transport
        sock = transport.get_extra_info("sockname")
        if sock is not None:
            self.local_address = (str(sock[0]), int(sock[1]))

    def _on_stream_lost(self, reason: str) -> None:
        """A TCP connection or serial device went away: one log line, then re-open."""
        if not self._closing:
            log.warning(
                "%s lost (%s); re-opening every %g s", self._label(), reason, self.reconnect_s
            )
        self._on_lost()

    def _udp_protocol(self) -> DatagramForwarder:
        return DatagramForwarder(
            lambda data, addr: self._on_bytes(data, addr, datagram=True),
            self._on_error,
            self._on_lost,
        )

    async def close(self) -> None:
        """Stop timers and close the socket."""
        await self._close_io()
        for fut in self._waiters.values():
            if not fut.done():
                fut.set_exception(CommandFailedError("link closed"))
        self._waiters.clear()

    @property
    def reopen_delay_s(self) -> float:
        """Delay between reconnection attempts (``reconnect_s``)."""
        return self.reconnect_s

    def _label(self) -> str:
        return f"vehicle link {self.where}"

    def _reopened(self) -> None:
        self.reconnects += 1
        log.info("vehicle link %s re-opened", self.where)

    # ------------------------------------------------------------------ plumbing
    def _dispatch(self, events: list[LinkEvent]) -> None:
        for ev in events:
            if isinstance(ev, CommandAccepted | CommandFailed):
                fut = self._waiters.pop(ev.handle, None)
                if fut is not None and not fut.done():
                    if isinstance(ev, CommandAccepted):
                        fut.set_result(ev)
                    else:
                        fut.set_exception(ev.as_error())
            deliver(self.on_event, ev, log, "link event")

    def _transmit(self) -> None:
        data = self.endpoint.datagrams_to_send(self._now())
        t = self._transport
        if t is None or not data:
            return
        try:
            # (selector datagram transports are not DatagramTransport subclasses at runtime)
            if isinstance(t, SerialChannel):
                self.dropped_frames_out += t.write_frames(data)
            elif self.where.scheme == "tcp":
                t.write(b"".join(data))  # type: ignore[attr-defined]
            elif self.where.scheme == "udpout":
                for d in data:
                    t.sendto(d)  # type: ignore[attr-defined]
            else:  # udpin: to the locked vehicle only
                dest = self.endpoint.destination
                if dest is None:
                    self.unsent_frames += len(data)
                    return
                for d in data:
                    t.sendto(d, dest)  # type: ignore[attr-defined]
        except OSError:
            self.socket_errors += 1

    def _pump(self) -> None:
        """Collect timer events, transmit, re-arm the timer."""
        if self._closing or self._loop is None:
            return
        self._dispatch(self.endpoint.handle_timer(self._now()))
        self._transmit()
        assert self._timer is not None
        self._timer.arm(self.endpoint.get_timer())

    def _on_timer(self) -> None:
        self._pump()

    def _on_bytes(self, data: bytes, addr: Addr | None, *, datagram: bool) -> None:
        if self._closing:
            return
        events = self.endpoint.feed(data, self._now(), datagram=datagram, source=addr)
        self._dispatch(events)
        self._pump()

    # ------------------------------------------------------------------ API
    def send_command(self, spec: CommandSpec, *, supersede: bool = False) -> int:
        """Send a command with retries; the outcome arrives as an event."""
        handle = self.endpoint.send_command(spec, self._now(), supersede=supersede)
        self._pump()
        return handle

    async def command(self, spec: CommandSpec, *, supersede: bool = False) -> CommandAccepted:
        """Send a command and wait for its final outcome.

        Raises
        ------
        CommandFailedError
            Refused by the vehicle or no answer after the retries.
        """
        assert self._loop is not None
        fut: asyncio.Future[CommandAccepted] = self._loop.create_future()
        handle = self.endpoint.commands.submit(spec, self._now(), supersede=supersede)
        self._waiters[handle] = fut
        self._pump()
        return await fut

    def send_message(self, msg: Any) -> None:
        """Queue a pymavlink message built with ``link.endpoint.mav.<name>_encode``."""
        self.endpoint.send_message(msg, self._now())
        self._pump()

    def send_position_target(self, target: PositionTarget) -> None:
        """Queue a SET_POSITION_TARGET_GLOBAL_INT to the vehicle."""
        self.endpoint.send_position_target(target, self._now())
        self._pump()

    def send_named_value_float(self, name: str, value: float) -> None:
        """NAMED_VALUE_FLOAT from component 191."""
        self.endpoint.send_named_value_float(name, value, self._now())
        self._pump()

    def send_statustext(self, text: str, severity: int = 6) -> None:
        """STATUSTEXT from component 191 (severity 6 = INFO)."""
        self.endpoint.send_statustext(text, severity)
        self._pump()
