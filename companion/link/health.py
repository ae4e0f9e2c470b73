"""Link health from MAVLink sequence numbers and heartbeats (pure, time passed in).

API
---
``LinkHealth(vehicle_sysid=0, lost_after_s=3.0)``

* ``on_message(sysid, compid, seq, is_heartbeat, now_s) -> list[HealthEvent]`` for every
  decoded frame (from :mod:`companion.link.codec`). Sequence gaps per ``(sysid, compid)``
  count as lost frames; a backwards jump of at most ``REORDER_WINDOW`` counts as reordered or
  duplicated, a larger one as a sender restart.
* ``check(now_s) -> list[HealthEvent]`` on timers: emits :class:`LinkLost` once the vehicle's
  HEARTBEAT has been silent for ``lost_after_s``.
* ``deadline_s() -> float | None``: when ``check`` next needs to run.
* ``snapshot(now_s) -> HealthSnapshot``: loss %, counters, link state.
* ``gaps``: every finished :class:`LinkGap` (start = last heartbeat before the loss,
  end = first heartbeat after it) so the flight history can record it.

``vehicle_sysid=0`` adopts the first system that sends a HEARTBEAT from an autopilot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "REORDER_WINDOW",
    "HealthEvent",
    "HealthSnapshot",
    "LinkEstablished",
    "LinkGap",
    "LinkHealth",
    "LinkLost",
    "LinkRecovered",
    "StreamStats",
]

REORDER_WINDOW = 16
"""A sequence number at most this far behind the expected one is a duplicate/reordered frame."""


@dataclass(frozen=True, slots=True)
class LinkEstablished:
    """First heartbeat from the vehicle."""

    sysid: int
    at_s: float


@dataclass(frozen=True, slots=True)
class LinkLost:
    """No heartbeat from the vehicle for ``lost_after_s``."""

    sysid: int
    last_heartbeat_s: float
    at_s: float


@dataclass(frozen=True, slots=True)
class LinkGap:
    """A period without the vehicle's heartbeat (from the last one before to the first after)."""

    sysid: int
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        """Length of the gap in seconds."""
        return self.end_s - self.start_s


@dataclass(frozen=True, slots=True)
class LinkRecovered:
    """The vehicle's heartbeat came back after a :class:`LinkLost`."""

    gap: LinkGap
    at_s: float


HealthEvent = LinkEstablished | LinkLost | LinkRecovered


@dataclass(slots=True)
class StreamStats:
    """Sequence accounting for one ``(sysid, compid)`` stream."""

    received: int = 0
    lost: int = 0
    reordered: int = 0
    last_seq: int = -1

    @property
    def loss_pct(self) -> float:
        """Lost frames as a percentage of frames expected."""
        expected = self.received + self.lost
        return 100.0 * self.lost / expected if expected else 0.0


@dataclass(frozen=True, slots=True)
class HealthSnapshot:
    """Link state at one instant."""

    vehicle_sysid: int
    up: bool
    loss_pct: float
    received: int
    lost: int
    reordered: int
    last_heartbeat_age_s: float | None
    gaps: int
    per_stream_loss_pct: dict[tuple[int, int], float] = field(default_factory=dict)


class LinkHealth:
    """Tracks sequence loss per stream and the vehicle heartbeat.

    Parameters
    ----------
    vehicle_sysid : int
        The vehicle's system id, or 0 to adopt the first autopilot heartbeat's system id.
    lost_after_s : float
        Heartbeat silence after which the link is declared lost (3 s like MAVSDK/QGC).
    own_ids : tuple[int, int]
        Our own ``(sysid, compid)``: frames with it (echoes) are ignored.
    """

    def __init__(
        self,
        vehicle_sysid: int = 0,
        lost_after_s: float = 3.0,
        own_ids: tuple[int, int] = (0, 0),
    ) -> None:
        if lost_after_s <= 0:
            raise ValueError("lost_after_s must be positive")
        self.vehicle_sysid = vehicle_sysid
        self.lost_after_s = lost_after_s
        self.own_ids = own_ids
        self.streams: dict[tuple[int, int], StreamStats] = {}
        self.gaps: list[LinkGap] = []
        self._last_hb_s: float | None = None
        self._up = False
        self._ever_up = False

    @property
    def up(self) -> bool:
        """True while the vehicle's heartbeat is fresh."""
        return self._up

    @property
    def last_heartbeat_s(self) -> float | None:
        """Time of the vehicle's last heartbeat, if any."""
        return self._last_hb_s

    def _count_seq(self, key: tuple[int, int], seq: int) -> None:
        st = self.streams.get(key)
        if st is None:
            st = self.streams[key] = StreamStats()
        if st.last_seq < 0:
            st.received += 1
            st.last_seq = seq
            return
        expected = (st.last_seq + 1) & 0xFF
        ahead = (seq - expected) & 0xFF
        behind = (expected - seq) & 0xFF
        if ahead == 0:
            st.received += 1
            st.last_seq = seq
        elif 0 < behind <= REORDER_WINDOW:
            # a late or duplicated frame: neither new nor lost; un-count one loss if we had one
            st.reordered += 1
            if st.lost > 0 and behind > 1:
                st.lost -= 1
                st.received += 1
        else:  # ahead < 256 - REORDER_WINDOW: frames in between were lost
            st.lost += ahead
            st.received += 1
            st.last_seq = seq

    def on_message(
        self,
        sysid: int,
        compid: int,
        seq: int,
        is_heartbeat: bool,
        now_s: float,
        *,
        from_autopilot: bool = True,
    ) -> list[HealthEvent]:
        """Account for one decoded frame.

        Parameters
        ----------
        sysid, compid, seq : int
            From the frame header.
        is_heartbeat : bool
            True for HEARTBEAT.
        now_s : float
            Current time (any monotonic clock, seconds).
        from_autopilot : bool
            For heartbeats: True when the sender is an autopilot (used to adopt the vehicle).

        Returns
        -------
        list[HealthEvent]
            :class:`LinkEstablished` or :class:`LinkRecovered` when this heartbeat brings the
            link up.
        """
        if (sysid, compid) == self.own_ids:
            return []
        self._count_seq((sysid, compid), seq)
        if not is_heartbeat:
            return []
        if self.vehicle_sysid == 0:
            if not from_autopilot:
                return []
            self.vehicle_sysid = sysid
        if sysid != self.vehicle_sysid:
            return []
        events: list[HealthEvent] = []
        if not self._up:
            if not self._ever_up:
                events.append(LinkEstablished(sysid, now_s))
                self._ever_up = True
            else:
                start = self._last_hb_s if self._last_hb_s is not None else now_s
                gap = LinkGap(sysid, start, now_s)
                self.gaps.append(gap)
                events.append(LinkRecovered(gap, now_s))
            self._up = True
        self._last_hb_s = now_s
        return events

    def check(self, now_s: float) -> list[HealthEvent]:
        """Declare the link lost if the vehicle's heartbeat is overdue."""
        last = self._last_hb_s
        if self._up and last is not None and now_s - last >= self.lost_after_s:
            self._up = False
            return [LinkLost(self.vehicle_sysid, last, now_s)]
        return []

    def deadline_s(self) -> float | None:
        """When :meth:`check` may next change the state (None when nothing is pending)."""
        if self._up and self._last_hb_s is not None:
            return self._last_hb_s + self.lost_after_s
        return None

    def snapshot(self, now_s: float) -> HealthSnapshot:
        """Counters and loss percentage over all streams."""
        received = sum(s.received for s in self.streams.values())
        lost = sum(s.lost for s in self.streams.values())
        reordered = sum(s.reordered for s in self.streams.values())
        expected = received + lost
        age = None if self._last_hb_s is None else now_s - self._last_hb_s
        return HealthSnapshot(
            vehicle_sysid=self.vehicle_sysid,
            up=self._up,
            loss_pct=100.0 * lost / expected if expected else 0.0,
            received=received,
            lost=lost,
            reordered=reordered,
            last_heartbeat_age_s=age,
            gaps=len(self.gaps),
            per_stream_loss_pct={k: v.loss_pct for k, v in self.streams.items()},
        )
