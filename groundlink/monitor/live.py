"""The asyncio edge of the monitor: link bytes -> frames -> the fleet reducer; commands out."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Iterable

from groundlink.fleet import FleetReducer
from groundlink.link import Link
from groundlink.monitor.commands import (
    GCS_COMPID,
    CommandOutcome,
    CommandSender,
    Outgoing,
)
from groundlink.tlog import Frame, StreamParser

log = logging.getLogger(__name__)

FrameObserver = Callable[[Frame, float], None]


async def pump(
    link: Link,
    reducer: FleetReducer,
    *,
    parser: StreamParser | None = None,
    clock: Callable[[], float] = time.time,
    stop: asyncio.Event | None = None,
    observers: Iterable[FrameObserver] = (),
) -> None:
    """Feed every valid frame arriving on ``link`` into ``reducer`` (and ``observers``) until
    ``stop`` is set; remember on ``link`` where each system was heard from."""
    p = parser or StreamParser()
    stop_event = stop or asyncio.Event()
    watchers = tuple(observers)
    while not stop_event.is_set():
        chunk = await link.recv(0.2)
        if chunk is None:
            continue
        now = clock()
        source = link.last_source
        for frame in p.feed(chunk, int(now * 1e6)):
            link.note_system(frame.sysid, frame.compid, source, now)
            reducer.apply(frame, now)
            for watch in watchers:
                watch(frame, now)


class LiveCommander:
    """RTL/LAND for the monitor: a :class:`CommandSender` over a live :class:`Link`.

    Outcomes (and each send) go to the reducer's message log, so the monitor shows them.

    Parameters
    ----------
    link
        The monitor's link (it knows where each system was heard from).
    reducer
        Its message log receives the command lines.
    sender
        The pure command logic (retries, ACK matching).
    clock
        ``now`` in seconds (UNIX time, like the reducer's frames).
    """

    def __init__(
        self,
        link: Link,
        reducer: FleetReducer,
        sender: CommandSender | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.link = link
        self.reducer = reducer
        self.sender = sender or CommandSender()
        self.clock = clock

    def _log(self, sysid: int, severity: int, text: str) -> None:
        self.reducer.add_log(self.clock(), sysid, GCS_COMPID, severity, text, "gcs")

    def _send(self, out: Outgoing) -> bool:
        try:
            return self.link.send_to_system(out.sysid, out.data)
        except OSError as exc:  # e.g. network unreachable: reported, never fatal
            self._log(out.sysid, 3, f"send failed: {exc}")
            return False

    def request(self, sysid: int, command: int) -> None:
        """Send ``command`` to ``sysid`` (and retry until it is answered)."""
        out = self.sender.request(sysid, command, self.clock())
        name = self._outcome_name(command)
        if self._send(out):
            self._log(sysid, 5, f"{name} sent to sys {sysid}")
        else:
            self._log(sysid, 3, f"{name} not sent: sys {sysid} has not been heard")

    @staticmethod
    def _outcome_name(command: int) -> str:
        return CommandOutcome(0, command, None, 0).name

    def _finished(self, outcomes: Iterable[CommandOutcome]) -> None:
        for o in outcomes:
            self._log(o.sysid, 6 if o.accepted else 3, o.text)

    def on_frame(self, frame: Frame, now_s: float) -> None:
        """A pump observer: match COMMAND_ACKs."""
        self._finished(self.sender.on_frame(frame, now_s))

    def tick(self) -> None:
        """Send due retries, report commands that ran out of attempts (call about 5 Hz)."""
        retries, done = self.sender.poll(self.clock())
        for out in retries:
            self._send(out)
        self._finished(done)
