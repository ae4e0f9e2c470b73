"""Vehicle reboot or replacement, detected from telemetry (pure).

Three signs, each a :class:`VehicleChange`:

* :class:`BootClock` — ``time_boot_ms`` going backwards by more than
  :data:`BACKWARDS_TOLERANCE_S`: the autopilot restarted (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
  a brown-out, a watchdog reset; MAVLink common.xml: ``time_boot_ms`` is the time since system
  boot). The companion's decisions are in *vehicle seconds* (the plan's ``t0_vehicle_s``, the
  leg windows, the flight history), so the clock keeps them continuous: after a reboot
  ``vehicle_s = time_boot_ms / 1000 + offset``, never going backwards. The mission clock is
  world time (the delivery window is), so the outage is counted: its length is the companion's
  monotonic time between the last sample of the old boot and the first of the new one, times
  the vehicle clock's *measured rate* (vehicle seconds per monotonic second over the boot so
  far: 1.0 for real hardware, the speed-up for ``sitl-mock --speedup``), and at least the new
  boot's own ``time_boot_ms`` (the vehicle has been up that long since the old one stopped).
  Without monotonic times (``mono_s=None``) or before a rate could be measured the rate is
  taken as 1.0 (or the previous boot's). ``SYSTEM_TIME.time_unix_usec`` is not used: the mock
  sends it only when asked, and real autopilots fill it from GPS time, which a fresh boot does
  not have yet (0 until a fix). Small backward steps (telemetry of different messages sampled
  at slightly different times, reordered datagrams) are ignored, as before. A wrap of the
  32-bit millisecond counter (49.7 days) is not a reboot.
* :class:`IdentityWatch` — the autopilot type (HEARTBEAT ``autopilot``) or the system id of the
  autopilot heartbeats on the vehicle link changes: another flight controller (or firmware)
  answers now. The endpoint (:class:`companion.link.codec.MavlinkEndpoint`) drops frames of
  other system ids, so the core sees a new system id only as frames counted in
  ``stats.other_system`` while no heartbeat of its own vehicle arrives; :meth:`IdentityWatch.
  on_foreign_frames` turns that into the change. Frames of the vehicle's *own* system id from
  another address are spoofing (the endpoint's lock, :mod:`companion.link.lock`): dropped and
  counted in ``stats.spoofed``, never seen here; after a link loss the lock is released, and a
  new autopilot of that id (any address) is seen by :meth:`IdentityWatch.on_heartbeat`.
* :func:`disarmed_in_flight` — the vehicle is disarmed on the ground while the pilot believes
  it is flying (cruise, or landing away from the pad): it rebooted, landed by a failsafe, or was
  disarmed by someone else.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Final

__all__ = [
    "BACKWARDS_TOLERANCE_S",
    "BootClock",
    "ChangeKind",
    "IdentityWatch",
    "VehicleChange",
    "disarmed_in_flight",
]

BACKWARDS_TOLERANCE_S: Final = 2.0
"""A ``time_boot_ms`` this much (or more) behind the latest one is a reboot."""
_WRAP_S: Final = 2**32 / 1000.0
RATE_SPAN_S: Final = 1.0
"""Monotonic seconds of one boot's samples needed before its clock rate counts as measured."""
RATE_RANGE: Final = (1e-3, 1e4)
"""Plausible vehicle seconds per monotonic second (a rate outside is clamped)."""
FOREIGN_FRAMES: Final = 20
"""Frames from another system id, with none from the vehicle, that mean it was replaced."""


class ChangeKind(enum.Enum):
    """How the vehicle changed."""

    REBOOTED = "rebooted"
    AUTOPILOT_CHANGED = "autopilot changed"
    SYSID_CHANGED = "system id changed"
    DISARMED_IN_FLIGHT = "disarmed in flight"


@dataclass(frozen=True)
class VehicleChange:
    """A detected reboot or replacement.

    Attributes
    ----------
    kind : ChangeKind
        What happened.
    detail : str
        One line for the log, e.g. ``"time_boot_ms went back from 812.4 s to 1.2 s"``.
    vehicle_s : float | None
        The (continuous) vehicle time it was detected at.
    """

    kind: ChangeKind
    detail: str
    vehicle_s: float | None = None

    @property
    def replaced(self) -> bool:
        """Another vehicle (not the same one restarted)."""
        return self.kind in (ChangeKind.AUTOPILOT_CHANGED, ChangeKind.SYSID_CHANGED)


class BootClock:
    """Continuous vehicle seconds from ``time_boot_ms`` across reboots (see the module notes).

    Examples
    --------
    A vehicle at speed-up 15 (15 vehicle s per monotonic s), down 5 monotonic s, back from 0:

    >>> c = BootClock()
    >>> c.on_boot_ms(100_000, mono_s=10.0) is None and c.on_boot_ms(130_000, mono_s=12.0) is None
    True
    >>> c.rate
    15.0
    >>> ch = c.on_boot_ms(100, mono_s=17.0)
    >>> ch.kind.value, ch.vehicle_s, round(c.vehicle_s, 1), round(c.last_outage_s, 1)
    ('rebooted', 130.0, 205.0, 75.0)
    """

    def __init__(self, tolerance_s: float = BACKWARDS_TOLERANCE_S) -> None:
        self.tolerance_s = tolerance_s
        self.offset_s = 0.0
        self.raw_s: float | None = None
        """The latest (largest) raw boot time since the last reboot."""
        self.vehicle_s: float | None = None
        self.reboots = 0
        self.rate: float | None = None
        """Measured vehicle seconds per monotonic second (``None``: not measured yet)."""
        self.last_outage_s = 0.0
        """Vehicle seconds counted for the latest reboot's outage."""
        self._mono_last: float | None = None
        self._anchor: tuple[float, float] | None = None  # (mono s, raw s) of this boot's start

    def _measure(self, s: float, mono_s: float | None) -> None:
        if mono_s is None:
            return
        self._mono_last = mono_s
        if self._anchor is None:
            self._anchor = (mono_s, s)
            return
        span = mono_s - self._anchor[0]
        if span >= RATE_SPAN_S:
            lo, hi = RATE_RANGE
            self.rate = min(hi, max(lo, (s - self._anchor[1]) / span))

    def on_boot_ms(self, time_boot_ms: int, mono_s: float | None = None) -> VehicleChange | None:
        """Fold one ``time_boot_ms`` received at monotonic ``mono_s`` (optional); returns the
        reboot when it is one."""
        s = time_boot_ms / 1000.0
        last = self.raw_s
        if last is not None and s < last:
            if last - s > _WRAP_S - 60.0:
                self.offset_s += _WRAP_S  # the 32-bit counter wrapped
            elif last - s >= self.tolerance_s:
                assert self.vehicle_s is not None
                before = self.vehicle_s
                gap_mono = 0.0
                if mono_s is not None and self._mono_last is not None:
                    gap_mono = max(0.0, mono_s - self._mono_last)
                rate = self.rate if self.rate is not None else 1.0
                self.last_outage_s = max(gap_mono * rate, s)
                self.offset_s = before + self.last_outage_s - s
                self.raw_s = s
                self.vehicle_s = s + self.offset_s
                self.reboots += 1
                self._anchor = None
                self._measure(s, mono_s)
                return VehicleChange(
                    ChangeKind.REBOOTED,
                    f"time_boot_ms went back from {last:.1f} s to {s:.1f} s; "
                    f"{self.last_outage_s:.1f} vehicle s counted for the outage",
                    before,
                )
            else:
                return None  # a little behind: reordered, or sampled a little earlier
        self.raw_s = s
        self.vehicle_s = s + self.offset_s
        self._measure(s, mono_s)
        return None


class IdentityWatch:
    """Notices another autopilot (type or system id) answering on the vehicle link."""

    def __init__(self) -> None:
        self.sysid: int | None = None
        self.autopilot: int | None = None
        self.vehicle_type: int | None = None
        self._foreign_base: int | None = None
        self._seen_up: int | None = None
        self.shared = False
        """Other systems were heard while ours was up too (their frames mean nothing)."""

    def on_heartbeat(self, sysid: int, autopilot: int, vehicle_type: int) -> VehicleChange | None:
        """One autopilot HEARTBEAT (component 1, autopilot not INVALID)."""
        self._foreign_base = None  # our vehicle speaks
        if self.sysid is None or self.autopilot is None:
            self.sysid, self.autopilot, self.vehicle_type = sysid, autopilot, vehicle_type
            return None
        change = None
        if sysid != self.sysid:
            change = VehicleChange(
                ChangeKind.SYSID_CHANGED, f"system id {self.sysid} -> {sysid} on the vehicle link"
            )
        elif autopilot != self.autopilot:
            change = VehicleChange(
                ChangeKind.AUTOPILOT_CHANGED,
                f"HEARTBEAT autopilot {self.autopilot} -> {autopilot} (MAV_AUTOPILOT)",
            )
        self.sysid, self.autopilot, self.vehicle_type = sysid, autopilot, vehicle_type
        return change

    def on_foreign_frames(self, other_system_total: int, link_up: bool) -> VehicleChange | None:
        """The endpoint's count of frames from other system ids, while our vehicle's link is
        down: :data:`FOREIGN_FRAMES` more of them than when it went down is a replacement
        (reported once per outage). A link that carries other systems while ours is up too (a
        mavlink-router hub, a shared radio) is shared: there the sign means nothing and is
        not used."""
        if link_up or self.sysid is None:
            if self._seen_up is not None and other_system_total > self._seen_up:
                self.shared = True
            self._seen_up = other_system_total
            self._foreign_base = None
            return None
        if self.shared:
            return None
        if self._foreign_base is None:
            self._foreign_base = other_system_total
            return None
        if other_system_total - self._foreign_base >= FOREIGN_FRAMES:
            self._foreign_base = 1 << 62  # once
            return VehicleChange(
                ChangeKind.SYSID_CHANGED,
                f"another system id answers on the vehicle link; none from system {self.sysid}",
            )
        return None


def disarmed_in_flight(
    flying_stage: bool, landing_stage: bool, armed: bool, on_ground: bool, pad_dist_m: float
) -> bool:
    """The vehicle is disarmed on the ground while the pilot believes it flies: cruising
    (``flying_stage``), or landing (``landing_stage``) more than 30 m from the pad."""
    if armed or not on_ground:
        return False
    return flying_stage or (landing_stage and pad_dist_m > 30.0)
