"""Serial ports for the asyncio edges: open with pyserial, read and write on the running loop.

:func:`open_serial` opens a device the way MAVProxy and MAVSDK do (raw 8N1 at the endpoint's
baud, no flow control) but non-blocking (``timeout=0``, ``write_timeout=0``) and exclusive
(``flock``, so a second program cannot open the same UART and steal half the bytes) and turns
every failure into a :class:`SerialPortError` with one line naming the cure: no such device,
permission denied (the ``dialout`` group), busy (another program holds it), not a serial
device.

:class:`SerialChannel` is the thin edge over one open port: the loop's ``add_reader`` on the
file descriptor hands each read to a callback; writes go through a bounded buffer of whole
frames (a frame that does not fit is dropped and counted, never half-written, so the far end's
framer never sees a cut frame from us), flushed with ``add_writer`` when the device pushes back.
A read error, an end of file (a USB adapter unplugged, the master side of a pseudo-terminal
closed: ``EIO``) or a write error closes the channel and calls ``on_lost`` once with the reason.
The channel is an :class:`asyncio.BaseTransport` so the edges' re-open logic
(:class:`companion.io._edge.LoopEdge`) treats it like a socket.

Linux serial devices belong to the ``dialout`` group (Debian/Ubuntu/Raspberry Pi OS; ``uucp``
on Arch); ArduPilot's and PX4's companion-computer pages ask for the same
(https://ardupilot.org/dev/docs/raspberry-pi-via-mavlink.html,
https://docs.px4.io/main/en/companion_computer/pixhawk_companion.html).
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import os
from collections.abc import Callable, Sequence
from typing import Any, Final

import serial

__all__ = [
    "DEFAULT_WRITE_BUFFER_BYTES",
    "SerialChannel",
    "SerialPortError",
    "open_serial",
]

DEFAULT_WRITE_BUFFER_BYTES: Final = 64 * 1024
"""Bytes queued for a slow or stalled device before new frames are dropped (about 1 s at
921600 baud, 11 s at 57600)."""
READ_CHUNK_BYTES: Final = 4096

_BUSY: Final = frozenset({errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK})


class SerialPortError(OSError):
    """A serial device could not be opened or used; ``str()`` is one line naming the cure."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(code, message)
        self.message = message

    def __str__(self) -> str:
        return self.message

    @property
    def not_found(self) -> bool:
        """The device does not exist (yet): worth retrying (USB not enumerated, pty not made)."""
        return self.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO)


def describe_error(device: str, code: int | None, detail: str) -> SerialPortError:
    """A :class:`SerialPortError` for ``device`` from an errno (None: unknown) and a detail."""
    c = code or 0
    if c in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
        msg = f"serial device {device} not found (is it plugged in? see ls /dev/serial/by-id)"
    elif c in (errno.EACCES, errno.EPERM):
        msg = (
            f"permission denied on serial device {device}: add your user to the dialout group "
            "(sudo usermod -aG dialout $USER, then log in again)"
        )
    elif c in _BUSY:
        msg = (
            f"serial device {device} is busy: another program (MAVProxy, mavlink-router, "
            "ModemManager, a second companion) holds it"
        )
    elif c in (errno.ENOTTY, errno.EINVAL):
        msg = f"{device} is not a serial device ({detail})"
    else:
        msg = f"serial device {device}: {detail}"
    return SerialPortError(c, msg)


def open_serial(device: str, baud: int, *, exclusive: bool = True) -> serial.Serial:
    """Open ``device`` at ``baud`` (8N1, no flow control), non-blocking and exclusive.

    Parameters
    ----------
    device : str
        Path such as ``/dev/ttyAMA0`` or ``/dev/serial/by-id/...`` (a symlink is fine).
    baud : int
        Baud rate (``SERIALn_BAUD`` on ArduPilot, ``SER_TEL2_BAUD`` on PX4 must match).
    exclusive : bool
        Take an exclusive ``flock`` on the device (pyserial ``exclusive=True``).

    Returns
    -------
    serial.Serial
        The open port; its ``fileno()`` is non-blocking.

    Raises
    ------
    SerialPortError
        One line: not found, permission denied (dialout), busy, not a serial device.
    """
    port = serial.Serial()
    port.port = device
    port.baudrate = baud
    port.timeout = 0
    port.write_timeout = 0
    port.exclusive = exclusive
    try:
        port.open()
    except serial.SerialException as exc:
        code = exc.errno if isinstance(exc.errno, int) else None
        detail = str(exc.strerror or exc)
        if code is None and "Could not configure port" in detail:
            code = errno.ENOTTY
        raise describe_error(device, code, detail) from None
    except (OSError, ValueError) as exc:  # termios.error on odd files, bad baud
        code = getattr(exc, "errno", None)
        raise describe_error(device, code if isinstance(code, int) else None, str(exc)) from None
    return port


class SerialChannel(asyncio.BaseTransport):
    """An open serial port on the running loop: reads to ``on_bytes``, bounded frame writes.

    Parameters
    ----------
    loop : asyncio.AbstractEventLoop
        The running loop.
    fd : int
        An open file descriptor (a pyserial port's ``fileno()``, a pseudo-terminal's master);
        made non-blocking.
    on_bytes : callable
        Called with each chunk read (any size: a byte stream, frames may be cut anywhere).
    on_lost : callable
        Called once with a one-line reason when the device goes away or fails.
    device : str
        What the logs call it.
    baud : int
        Its baud rate (informative).
    close_fd : callable, optional
        Closes the device (default ``os.close(fd)``).
    max_buffer_bytes : int
        Write buffer bound; a frame that would exceed it is dropped (``dropped_frames``).
    """

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        fd: int,
        on_bytes: Callable[[bytes], None],
        on_lost: Callable[[str], None],
        *,
        device: str,
        baud: int,
        close_fd: Callable[[], None] | None = None,
        max_buffer_bytes: int = DEFAULT_WRITE_BUFFER_BYTES,
    ) -> None:
        super().__init__()
        self._loop = loop
        self._fd: int | None = fd
        self._close_fd = close_fd if close_fd is not None else (lambda: os.close(fd))
        self._on_bytes = on_bytes
        self._on_lost = on_lost
        self.max_buffer_bytes = max_buffer_bytes
        self._pending = bytearray()
        self._writing = False
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_frames = 0
        self.write_stalls = 0
        self.device = device
        self.baud = baud
        os.set_blocking(fd, False)
        loop.add_reader(fd, self._readable)

    @classmethod
    def from_port(
        cls,
        loop: asyncio.AbstractEventLoop,
        port: serial.Serial,
        on_bytes: Callable[[bytes], None],
        on_lost: Callable[[str], None],
        *,
        max_buffer_bytes: int = DEFAULT_WRITE_BUFFER_BYTES,
    ) -> SerialChannel:
        """A channel over a pyserial port (:func:`open_serial`); closing it closes the port."""
        return cls(
            loop,
            port.fileno(),
            on_bytes,
            on_lost,
            device=str(port.port),
            baud=int(port.baudrate),
            close_fd=port.close,
            max_buffer_bytes=max_buffer_bytes,
        )

    # ------------------------------------------------------------------ transport API
    def is_closing(self) -> bool:
        """True once closed (by us or by a device error)."""
        return self._fd is None

    def close(self) -> None:
        """Stop reading and writing and close the device (idempotent, no ``on_lost``)."""
        self._shutdown()

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        """``"device"`` and ``"baud"``; anything else: ``default``."""
        if name == "device":
            return self.device
        if name == "baud":
            return self.baud
        return default

    @property
    def buffered_bytes(self) -> int:
        """Bytes waiting for the device."""
        return len(self._pending)

    def write_frames(self, frames: Sequence[bytes]) -> int:
        """Queue whole frames and write what the device takes now; returns frames dropped."""
        if self._fd is None:
            return len(frames)
        dropped = 0
        for f in frames:
            if len(self._pending) + len(f) > self.max_buffer_bytes:
                dropped += 1
                continue
            self._pending += f
        self.dropped_frames += dropped
        if not self._writing:
            self._flush()
        return dropped

    # ------------------------------------------------------------------ loop callbacks
    def _readable(self) -> None:
        fd = self._fd
        if fd is None:
            return
        try:
            data = os.read(fd, READ_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._lost(f"read error: {exc.strerror or exc}")
            return
        if not data:
            self._lost("device closed (end of file)")
            return
        self.bytes_in += len(data)
        self._on_bytes(data)

    def _flush(self) -> None:
        fd = self._fd
        if fd is None:
            return
        while self._pending:
            try:
                n = os.write(fd, self._pending)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError as exc:
                self._lost(f"write error: {exc.strerror or exc}")
                return
            if n <= 0:
                break
            self.bytes_out += n
            del self._pending[:n]
        if self._pending and not self._writing:
            self.write_stalls += 1
            self._writing = True
            self._loop.add_writer(fd, self._flush)
        elif not self._pending and self._writing:
            self._writing = False
            self._loop.remove_writer(fd)

    def _lost(self, reason: str) -> None:
        if self._fd is None:
            return
        self._shutdown()
        self._on_lost(reason)

    def _shutdown(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        self._loop.remove_reader(fd)
        if self._writing:
            self._loop.remove_writer(fd)
            self._writing = False
        self._pending.clear()
        with contextlib.suppress(OSError, serial.SerialException):
            self._close_fd()
