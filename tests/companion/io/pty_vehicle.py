"""A sans-IO mock :class:`~sitl_mock.vehicle.Vehicle` behind the master end of a pseudo-terminal.

The companion opens the slave end through a symlink (``link_path``), as it would open
``/dev/serial/by-id/...``. :meth:`PtyVehicle.unplug` closes the pty and removes the symlink (a
USB adapter pulled out: the companion's reads fail with EIO, re-opening finds no device);
:meth:`PtyVehicle.plug` makes a new pty behind the same symlink. Bytes to the companion are
written in pieces of random size (``max_chunk``), optionally with garbage between frames, so
the companion's stream framing is exercised; a piece the pty does not take is dropped and
counted (never a blocking write).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import random
import tty
from pathlib import Path

from companion.core.skyway import default_network
from companion.mavlink.framing import Framer
from sitl_mock.vehicle import Vehicle, VehicleConfig
from sitl_mock.world import World


class PtyVehicle:
    """Vehicle 1 on a pty; its simulated clock runs ``speedup`` times the loop clock."""

    def __init__(
        self,
        link_path: Path,
        *,
        speedup: float = 4.0,
        max_chunk: int = 0,
        garbage_every: int = 0,
        seed: int = 1,
    ) -> None:
        self.link_path = link_path
        self.speedup = speedup
        self.max_chunk = max_chunk
        self.garbage_every = garbage_every
        self.rng = random.Random(seed)
        self.vehicle = Vehicle(VehicleConfig(sysid=1), World(default_network()), 1.7e9)
        self.framer = Framer()
        self.master: int | None = None
        self.slave: int | None = None
        self.dropped_writes = 0
        self.garbage_bytes_sent = 0
        self.frames_sent = 0
        self._loop = asyncio.get_running_loop()
        self._t0 = self._loop.time()
        self._task: asyncio.Task[None] | None = None

    def now_s(self) -> float:
        """The vehicle's simulated time."""
        return (self._loop.time() - self._t0) * self.speedup

    def plug(self) -> None:
        """A new pty behind ``link_path``."""
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master, self.slave = master, slave
        self.framer.reset()
        if self.link_path.is_symlink():
            self.link_path.unlink()
        self.link_path.symlink_to(os.ttyname(slave))
        self._loop.add_reader(master, self._readable)

    def unplug(self) -> None:
        """Close the pty and remove the symlink."""
        if self.master is not None:
            self._loop.remove_reader(self.master)
            os.close(self.master)
        if self.slave is not None:
            os.close(self.slave)
        self.master = self.slave = None
        with contextlib.suppress(FileNotFoundError):
            self.link_path.unlink()

    def _readable(self) -> None:
        assert self.master is not None
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return  # nobody on the slave end right now
        frames = self.framer.feed(data)
        if frames:
            self.vehicle.receive(b"".join(f.raw for f in frames), self.now_s())

    def _write(self, data: bytes) -> None:
        if self.master is None:
            return
        try:
            n = os.write(self.master, data)
        except OSError:
            n = 0
        if n < len(data):
            self.dropped_writes += 1

    def pump(self) -> None:
        """Send what the vehicle has to say now."""
        frames = self.vehicle.datagrams_to_send(self.now_s())
        if self.master is None:
            return
        stream = bytearray()
        for f in frames:
            self.frames_sent += 1
            if self.garbage_every and self.frames_sent % self.garbage_every == 0:
                junk = bytes(self.rng.randrange(0, 0xFD) for _ in range(self.rng.randint(1, 9)))
                stream += junk
                self.garbage_bytes_sent += len(junk)
            stream += f
        if not self.max_chunk:
            if stream:
                self._write(bytes(stream))
            return
        i = 0
        while i < len(stream):
            n = self.rng.randint(1, self.max_chunk)
            self._write(bytes(stream[i : i + n]))
            i += n

    async def _run(self) -> None:
        while True:
            self.pump()
            await asyncio.sleep(0.01)

    async def __aenter__(self) -> PtyVehicle:
        self.plug()
        self._task = self._loop.create_task(self._run())
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        self.unplug()
