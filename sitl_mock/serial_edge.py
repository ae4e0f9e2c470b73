"""``sitl-mock --serial``: a vehicle's companion link over a pseudo-terminal or a serial device.

A real flight controller talks to its companion computer over a UART (ArduPilot ``SERIALn``
with ``SERIALn_PROTOCOL = 2``, PX4 ``TELEM2`` with ``MAV_1_CONFIG``) and to the ground station
over a radio. ``--serial N=...`` gives mock vehicle N the same shape: its companion link moves
from UDP ``BASE_PORT+N-1`` to a byte stream, while the ground station (``--gcs``) and whoever
sends it datagrams keep getting it over UDP.

Forms of ``SPEC`` (:func:`parse_serial_spec`)::

    1=pty                  a new pseudo-terminal; its slave path (/dev/pts/K) is printed
    1=pty:/tmp/mock1       the same plus a symlink /tmp/mock1 -> /dev/pts/K (socat's link=)
    1=/dev/ttyUSB0,57600   a real device (any serial form of companion.mavlink.connection:
    1=serial:/dev/ttyS0:921600   MAVProxy's DEVICE,BAUD or MAVSDK's serial:DEVICE:BAUD)

A companion then uses ``vehicle = "serial:/tmp/mock1:921600"`` (the baud is ignored by a pty).

How it plugs into :mod:`sitl_mock.server` without changing it: the serial link is one more
*address* of the vehicle's :class:`~sitl_mock.server.VehicleEndpoint`, ``("serial:PATH", 0)``.
Bytes read from the device are cut into whole frames (the project's framer in stream mode, so
frames split across reads are reassembled) and handed to ``endpoint.datagram_received`` from
that address; the endpoint's transport is wrapped so that ``sendto(frame, that address)``
writes to the device. Whatever routing the endpoint applies to its addresses (telemetry to
every destination, replies to the sender) therefore applies to the serial link as well. The
companion's UDP destination of that vehicle is replaced by the serial address.

The pty is created in raw mode (``tty.setraw``: no echo, no CR/LF translation; otherwise the
mock would read its own frames back) and the mock keeps the slave end open too, so a companion
may close and re-open it (restart) without the pty going away. A real device that fails (USB
unplugged) is closed and re-opened every ``reconnect_s`` with one log line per change of state.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import tty
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.io.serial_port import SerialChannel, SerialPortError, open_serial
from companion.mavlink.connection import EndpointError, parse_endpoint
from companion.mavlink.framing import Framer
from sitl_mock.server import Swarm, VehicleEndpoint

__all__ = [
    "SerialSpec",
    "SerialSpecError",
    "VehicleSerialLink",
    "attach_serial",
    "parse_serial_spec",
]

log = logging.getLogger(__name__)

Addr = tuple[str, int]

PTY_BUFFER_BYTES = 8192
"""What the mock queues for a pty nobody reads (beyond the kernel's own buffer): a UART's
transmitter does not wait for a reader, so a companion that (re)opens the pty gets at most a
fraction of a second of old frames, not minutes of them."""


class SerialSpecError(ValueError):
    """A ``--serial`` value could not be understood (one line)."""


@dataclass(frozen=True, slots=True)
class SerialSpec:
    """Which vehicle goes on which serial link.

    Attributes
    ----------
    sysid : int
        The vehicle (system id, 1..N).
    pty : bool
        True: a new pseudo-terminal; False: the real ``device``.
    link_path : Path | None
        With a pty: a symlink to create to its slave path.
    device : str
        A real device path ('' for a pty).
    baud : int
        Its baud rate (0 for a pty).
    """

    sysid: int
    pty: bool
    link_path: Path | None = None
    device: str = ""
    baud: int = 0


def parse_serial_spec(text: str) -> SerialSpec:
    """Parse ``N=pty``, ``N=pty:PATH``, ``N=/dev/X,BAUD`` or ``N=serial:/dev/X:BAUD``.

    Examples
    --------
    >>> parse_serial_spec("2=pty:/tmp/mock2")
    SerialSpec(sysid=2, pty=True, link_path=PosixPath('/tmp/mock2'), device='', baud=0)
    >>> parse_serial_spec("1=/dev/ttyUSB0,57600").device
    '/dev/ttyUSB0'
    >>> parse_serial_spec("pty")
    Traceback (most recent call last):
    ...
    sitl_mock.serial_edge.SerialSpecError: --serial 'pty' must look like N=pty, N=pty:PATH or \
N=/dev/ttyUSB0,57600 (N: the vehicle's system id)
    """
    head, eq, rest = text.strip().partition("=")
    usage = (
        f"--serial {text!r} must look like N=pty, N=pty:PATH or N=/dev/ttyUSB0,57600 "
        "(N: the vehicle's system id)"
    )
    if not eq or not head.strip().isdigit() or not rest.strip():
        raise SerialSpecError(usage)
    sysid = int(head)
    if not 1 <= sysid <= 255:
        raise SerialSpecError(f"--serial {text!r}: system id must be 1..255")
    rest = rest.strip()
    if rest.lower() == "pty":
        return SerialSpec(sysid, True)
    if rest.lower().startswith("pty:"):
        path = rest[4:]
        if not path:
            raise SerialSpecError(usage)
        return SerialSpec(sysid, True, Path(path))
    try:
        ep = parse_endpoint(rest)
    except EndpointError as exc:
        raise SerialSpecError(f"--serial {text!r}: {exc}") from None
    if ep.scheme != "serial":
        raise SerialSpecError(usage)
    return SerialSpec(sysid, False, None, ep.device, ep.baud)


class _Router(asyncio.DatagramTransport):
    """The vehicle endpoint's UDP transport, with serial addresses written to their links."""

    def __init__(self, inner: asyncio.DatagramTransport) -> None:
        super().__init__()
        self.inner = inner
        self.links: dict[Addr, VehicleSerialLink] = {}

    def sendto(self, data: Any, addr: Any = None) -> None:
        link = self.links.get(addr) if addr is not None else None
        if link is not None:
            link.write(bytes(data))
        else:
            self.inner.sendto(data, addr)

    def is_closing(self) -> bool:
        return self.inner.is_closing()

    def close(self) -> None:
        self.inner.close()

    def abort(self) -> None:
        self.inner.abort()

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return self.inner.get_extra_info(name, default)


class VehicleSerialLink:
    """One vehicle's serial (pty or device) link, attached to its UDP endpoint.

    Parameters
    ----------
    endpoint : VehicleEndpoint
        The vehicle's endpoint (already started: its transport is open).
    spec : SerialSpec
        What to open.
    replaces : tuple[str, int] | None
        The companion's UDP destination this link takes over (removed from the endpoint).
    reconnect_s : float
        Re-open period of a real device that went away.
    """

    def __init__(
        self,
        endpoint: VehicleEndpoint,
        spec: SerialSpec,
        replaces: Addr | None = None,
        *,
        reconnect_s: float = 1.0,
    ) -> None:
        self.endpoint = endpoint
        self.spec = spec
        self.replaces = replaces
        self.reconnect_s = reconnect_s
        self.framer = Framer()
        self.channel: SerialChannel | None = None
        self.path = ""
        """The pty's slave path, or the device."""
        self.address: Addr = ("", 0)
        self.frames_in = 0
        self.reopens = 0
        self._slave_fd: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._closing = False
        self._last_error = ""

    @property
    def dropped_frames(self) -> int:
        """Frames dropped because the device did not take them (bounded write buffer)."""
        return 0 if self.channel is None else self.channel.dropped_frames

    async def start(self) -> None:
        """Open the pty or the device and attach to the endpoint.

        Raises
        ------
        SerialPortError
            A real device that may not be opened (permission, busy, not a tty); one that is
            not there yet is waited for.
        OSError
            The pty's symlink path is taken by something that is not a symlink.
        """
        self._loop = asyncio.get_running_loop()
        ep = self.endpoint
        if ep.transport is None:
            raise RuntimeError("start the swarm before attaching a serial link")
        if self.spec.pty:
            self._open_pty()
        else:
            self.path = self.spec.device
            try:
                self._open_device()
            except SerialPortError as exc:
                if not exc.not_found:
                    raise
                self._note_failure(str(exc))
                self._task = self._loop.create_task(self._reopen())
        self.address = (f"serial:{self.path}", 0)
        router = ep.transport if isinstance(ep.transport, _Router) else _Router(ep.transport)
        router.links[self.address] = self
        ep.transport = router
        if self.replaces is not None and self.replaces in ep.fixed:
            ep.fixed[ep.fixed.index(self.replaces)] = self.address
        else:
            ep.fixed.append(self.address)

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        self._slave_fd = slave
        self.path = os.ttyname(slave)
        link = self.spec.link_path
        if link is not None:
            if link.is_symlink():
                link.unlink()
            elif link.exists():
                os.close(master)
                os.close(slave)
                raise OSError(17, f"--serial: {link} exists and is not a symlink; remove it")
            link.symlink_to(self.path)
        assert self._loop is not None
        self.channel = SerialChannel(
            self._loop,
            master,
            self._on_bytes,
            self._on_lost,
            device=self.path,
            baud=0,
            max_buffer_bytes=PTY_BUFFER_BYTES,
        )

    def _open_device(self) -> None:
        assert self._loop is not None
        port = open_serial(self.spec.device, self.spec.baud)
        self.channel = SerialChannel.from_port(self._loop, port, self._on_bytes, self._on_lost)
        self.framer.reset()

    def _note_failure(self, reason: str) -> None:
        if reason != self._last_error:
            log.warning(
                "vehicle %d serial %s: %s; retrying every %g s",
                self.spec.sysid, self.path, reason, self.reconnect_s,
            )  # fmt: skip
            self._last_error = reason

    async def _reopen(self) -> None:
        while not self._closing and self.channel is None:
            await asyncio.sleep(self.reconnect_s)
            try:
                self._open_device()
            except SerialPortError as exc:
                self._note_failure(str(exc))
                continue
            self._last_error = ""
            self.reopens += 1
            log.info("vehicle %d serial %s: open", self.spec.sysid, self.path)

    def _on_lost(self, reason: str) -> None:
        self.channel = None
        if self._closing:
            return
        log.warning("vehicle %d serial %s lost: %s", self.spec.sysid, self.path, reason)
        if self.spec.pty or self._loop is None:
            return  # we hold both ends of a pty: only our own close ends it
        self._last_error = reason
        self._task = self._loop.create_task(self._reopen())

    def _on_bytes(self, data: bytes) -> None:
        frames = self.framer.feed(data)
        if not frames:
            return
        self.frames_in += len(frames)
        self.endpoint.datagram_received(b"".join(f.raw for f in frames), self.address)

    def write(self, frame: bytes) -> None:
        """Send one frame to the companion (dropped while the device is away)."""
        if self.channel is not None:
            self.channel.write_frames([frame])

    def close(self) -> None:
        """Close the device or pty (and remove the pty's symlink if it is still ours)."""
        self._closing = True
        if self._task is not None:
            self._task.cancel()
        if self.channel is not None:
            self.channel.close()
            self.channel = None
        if self._slave_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._slave_fd)
            self._slave_fd = None
        link = self.spec.link_path
        if self.spec.pty and link is not None and link.is_symlink():
            with contextlib.suppress(OSError):
                if os.readlink(link) == self.path:
                    link.unlink()

    def describe(self) -> str:
        """One line for the log: which vehicle, which path, what a companion should use."""
        if self.spec.pty:
            where = str(self.spec.link_path) if self.spec.link_path is not None else self.path
            extra = f" (link {self.spec.link_path})" if self.spec.link_path is not None else ""
            return (
                f"vehicle {self.spec.sysid} on serial pty {self.path}{extra}: companion "
                f"vehicle = serial:{where}:921600"
            )
        return f"vehicle {self.spec.sysid} on serial {self.spec.device} at {self.spec.baud} baud"


async def attach_serial(swarm: Swarm, specs: Sequence[SerialSpec]) -> list[VehicleSerialLink]:
    """Open every ``--serial`` link of a started swarm (raises on the first that fails, after
    closing those already opened).

    Raises
    ------
    SerialSpecError
        A system id the swarm does not have, or named twice.
    SerialPortError, OSError
        From :meth:`VehicleSerialLink.start`.
    """
    cfg = swarm.config
    by_sysid = {ep.vehicle.sysid: ep for ep in swarm.endpoints}
    seen: set[int] = set()
    for s in specs:
        if s.sysid not in by_sysid:
            raise SerialSpecError(f"--serial {s.sysid}=...: the swarm has vehicles 1..{cfg.count}")
        if s.sysid in seen:
            raise SerialSpecError(f"--serial: vehicle {s.sysid} is given twice")
        seen.add(s.sysid)
    links: list[VehicleSerialLink] = []
    try:
        for s in specs:
            companion = (cfg.companion_host, cfg.base_port + s.sysid - 1)
            link = VehicleSerialLink(by_sysid[s.sysid], s, companion)
            await link.start()
            links.append(link)
    except BaseException:
        for link in links:
            link.close()
        raise
    return links
