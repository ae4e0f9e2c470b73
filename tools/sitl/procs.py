"""The harness's process and socket edges (``python -m tools.sitl_test``): child processes,
free ports, the watcher's TCP client and the ``--tap`` relay. The decisions are in the pure
modules beside this one (:mod:`tools.sitl.watch`, :mod:`tools.sitl.tap`, :mod:`tools.sitl.summary`).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
from pathlib import Path
from typing import IO

from tools.sitl.tap import CommandTap
from tools.sitl.watch import TruthWatcher

__all__ = ["Child", "free_udp_ports", "relay", "tcp_free", "watch"]


class Child:
    """A process in its own group, its output in a log file; stopped by its pid."""

    def __init__(self, name: str, argv: list[str], cwd: Path, log_path: Path) -> None:
        self.name = name
        self.log_path = log_path
        cwd.mkdir(parents=True, exist_ok=True)
        self._fh: IO[bytes] = log_path.open("wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen(
            argv, cwd=str(cwd), stdout=self._fh, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, env=env, start_new_session=True,
        )  # fmt: skip

    def lines(self) -> list[str]:
        """The output so far (SITL's console pads lines with spaces and carriage returns)."""
        text = self.log_path.read_bytes().decode("utf-8", "replace")
        return [ln.strip() for ln in text.replace("\r", "\n").splitlines() if ln.strip()]

    def alive(self) -> bool:
        """Still running."""
        return self.p.poll() is None

    def stop(self, first: int = signal.SIGINT, grace_s: float = 5.0) -> None:
        """``first`` (SIGINT lets a companion write its report), then SIGTERM, then SIGKILL."""
        for sig, wait in ((first, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.p.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.p.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.p.wait(wait)
        self._fh.close()


def tcp_free(port: int) -> bool:
    """Nobody listens on ``port`` (connections of a previous run in TIME_WAIT do not count:
    SITL binds with SO_REUSEADDR, so does this check)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def free_udp_ports(n: int) -> list[int]:
    """``n`` distinct loopback UDP ports the OS says are free right now."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


async def watch(port: int, watcher: TruthWatcher, stop: asyncio.Event) -> None:
    """Keep a TCP client on ``port`` (SITL's SERIAL1, which opens after SERIAL0's client
    connects and closes on a reboot) feeding ``watcher``; bounded by ``stop``."""
    loop = asyncio.get_running_loop()
    while not stop.is_set():
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
        except OSError:
            await asyncio.sleep(0.5)
            continue
        watcher.connected(loop.time())
        try:
            while not stop.is_set():
                for frame in watcher.outgoing(loop.time()):
                    writer.write(frame)
                try:
                    data = await asyncio.wait_for(reader.read(65536), 0.2)
                except TimeoutError:
                    continue
                if not data:
                    break
                watcher.feed(data, loop.time())
        except OSError:
            pass
        finally:
            watcher.disconnected()
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()


async def relay(vehicle_port: int, tap: CommandTap) -> asyncio.Server:
    """``--tap``: a loopback TCP relay to SITL's SERIAL0 on a free port, both directions fed to
    ``tap``. One companion connection at a time, as SERIAL0 itself."""
    loop = asyncio.get_running_loop()

    async def pump(r: asyncio.StreamReader, w: asyncio.StreamWriter, up: bool) -> None:
        try:
            while data := await r.read(65536):
                (tap.from_companion if up else tap.from_vehicle)(data, loop.time())
                w.write(data)
                await w.drain()
        except OSError:
            pass
        finally:
            w.close()

    async def client(cr: asyncio.StreamReader, cw: asyncio.StreamWriter) -> None:
        try:
            vr, vw = await asyncio.open_connection("127.0.0.1", vehicle_port)
            await asyncio.gather(pump(cr, vw, True), pump(vr, cw, False))
        except (OSError, asyncio.CancelledError):  # SITL gone (refused), or the run is over
            cw.close()

    return await asyncio.start_server(client, "127.0.0.1", 0)
