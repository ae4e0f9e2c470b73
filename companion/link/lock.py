"""The vehicle lock: which source is the vehicle, and what to do with frames that claim to be it.

Rule
----
The link locks to the first ``(source, sysid, component)`` that speaks *as the vehicle*: an
autopilot HEARTBEAT (``autopilot`` not MAV_AUTOPILOT_INVALID) with the configured system id
(or any system id with ``vehicle_sysid=0``, which then adopts it). ``source`` is the UDP
address the datagram came from; a byte stream (TCP, serial) has one peer and passes ``None``,
so there the lock is on ``(sysid, component)``.

While locked:

* frames claiming the locked system id from another source are dropped and counted
  (``EndpointStats.spoofed``), reported with the address: one :class:`VehicleSpoofed` line per
  new source (at most :data:`MAX_SOURCE_LINES` of them, so an attacker rotating ports cannot
  flood the log), then one summary every :data:`SUMMARY_EVERY_S` while more arrive;
* on the locked source, an autopilot HEARTBEAT with the locked system id but another component
  (a second "autopilot" on one peer) is dropped and counted the same way; other components of
  the vehicle (camera, gimbal) pass;
* frames of *other* system ids are not spoofing (a mavlink-router hub carries several
  systems): the endpoint handles them as before (``other_system``);
* everything we send goes to the locked source only (the UDP edge no longer answers "whoever
  spoke last", which is what pymavlink's ``mavutil`` udpin does; MAVSDK's ``UdpConnection``
  sends to every address it heard, ``add_remote_impl`` in ``udp_connection.cpp``).

The lock is released only when the link is lost (no heartbeat from the locked source for the
loss timeout, :class:`companion.link.health.LinkHealth`); the system id stays. The next autopilot
HEARTBEAT of that system id, from any source, locks again: a vehicle whose address changed
(DHCP lease, router restart) is re-acquired after one loss timeout.

Trade-off: the first speaker wins. An attacker who speaks before the vehicle (or while its link
is lost) is locked to and the real vehicle is reported as the spoofer. Address locking only
stops a second sender from taking over a working link; the real defence is MAVLink 2 signing
(``swarm.sign_key``), which rejects frames not signed with the shared key before they reach the
lock (https://mavlink.io/en/guide/message_signing.html).
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Final

from companion.link.notices import VehicleSpoofed, format_source

__all__ = ["MAX_SOURCE_LINES", "MAX_TRACKED_SOURCES", "SUMMARY_EVERY_S", "VehicleLock"]

SUMMARY_EVERY_S: Final = 10.0
"""A summary of the spoofed frames dropped at most this often (monotonic s)."""
MAX_SOURCE_LINES: Final = 8
"""New-source lines before further new sources only go into the summary."""
MAX_TRACKED_SOURCES: Final = 256
"""Sources remembered (for "new source" lines); beyond this they are not told apart."""

Source = Hashable | None


class VehicleLock:
    """Locks the vehicle link to one source (see the module notes; pure, time passed in).

    Parameters
    ----------
    summary_every_s : float
        Period of the spoof summaries.
    """

    def __init__(self, summary_every_s: float = SUMMARY_EVERY_S) -> None:
        if summary_every_s <= 0:
            raise ValueError("summary_every_s must be positive")
        self.summary_every_s = summary_every_s
        self.locked: tuple[Source, int, int] | None = None
        """``(source, sysid, compid)`` of the vehicle while locked."""
        self.last_source: Source = None
        """The source of the latest lock (kept after a release: where to keep sending)."""
        self.ever_locked = False
        self.sysid = 0
        """The system id of the latest lock."""
        self.total = 0
        """Spoofed frames dropped since the start."""
        self._seen: set[Source] = set()
        self._lines = 0
        self._pending = 0
        self._pending_sources: set[Source] = set()
        self._next_summary_s: float | None = None
        self._reports: list[VehicleSpoofed] = []

    # ------------------------------------------------------------------ state
    @property
    def is_locked(self) -> bool:
        """Whether a vehicle source is locked."""
        return self.locked is not None

    @property
    def destination(self) -> Source:
        """Where to send: the locked source, else the last locked one (``None``: none yet)."""
        return self.locked[0] if self.locked is not None else self.last_source

    def acquire(self, source: Source, sysid: int, compid: int) -> None:
        """Lock to ``(source, sysid, compid)`` (an autopilot HEARTBEAT while unlocked)."""
        self.locked = (source, sysid, compid)
        self.last_source = source
        self.sysid = sysid
        self.ever_locked = True

    def release(self) -> None:
        """The link was lost: the next autopilot HEARTBEAT of the system locks again."""
        self.locked = None

    def holds(self, source: Source, sysid: int, compid: int) -> bool:
        """Whether this frame is the locked vehicle's own (source, sysid and component)."""
        return self.locked == (source, sysid, compid)

    # ------------------------------------------------------------------ frames
    def is_spoof(
        self, source: Source, sysid: int, compid: int, autopilot_hb: bool, now_s: float
    ) -> bool:
        """Whether a frame claiming ``sysid`` must be dropped as spoofed (then counted and, for
        a new source, reported).

        Parameters
        ----------
        source, sysid, compid
            Where the frame came from and its header ids.
        autopilot_hb : bool
            The frame is a HEARTBEAT of an autopilot.
        now_s : float
            Monotonic time.
        """
        lk = self.locked
        if lk is None or sysid != lk[1]:
            return False
        if source == lk[0] and (compid == lk[2] or not autopilot_hb):
            return False
        self.total += 1
        self._pending += 1
        if self._next_summary_s is None:
            self._next_summary_s = now_s + self.summary_every_s
        new = source not in self._seen
        if new and len(self._seen) < MAX_TRACKED_SOURCES:
            self._seen.add(source)
        if len(self._pending_sources) < MAX_TRACKED_SOURCES:
            self._pending_sources.add(source)
        if new and self._lines < MAX_SOURCE_LINES:
            self._lines += 1
            self._pending -= 1  # told in this line; the summary counts the rest
            self._pending_sources.discard(source)
            where = format_source(source)
            if source == lk[0]:
                where = f"component {compid} on {where}"
            self._reports.append(
                VehicleSpoofed(where, sysid, 1, self.total, True, format_source(lk[0]), now_s)
            )
        return True

    # ------------------------------------------------------------------ timers
    def check(self, now_s: float) -> list[VehicleSpoofed]:
        """Reports due: the new-source lines, and the summary once its period is over."""
        due = self._next_summary_s
        if due is not None and now_s >= due:
            if self._pending:
                srcs = self._pending_sources
                where = (
                    format_source(next(iter(srcs))) if len(srcs) == 1 else f"{len(srcs)} sources"
                )
                locked = format_source(self.destination)
                self._reports.append(
                    VehicleSpoofed(
                        where, self.sysid, self._pending, self.total, False, locked, now_s
                    )
                )
                self._next_summary_s = now_s + self.summary_every_s
            else:
                self._next_summary_s = None  # quiet: the next spoofed frame starts a period
            self._pending = 0
            self._pending_sources = set()
        out, self._reports = self._reports, []
        return out

    def deadline_s(self) -> float | None:
        """When :meth:`check` next has a summary to give."""
        return self._next_summary_s
