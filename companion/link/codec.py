"""Sans-IO MAVLink endpoint for the companion (bytes in, events and bytes out; no sockets).

API
---
``ep = MavlinkEndpoint(EndpointConfig(vehicle_sysid=1, sign_key_hex=None))``

* ``ep.feed(data, now_s, datagram=True, source=None) -> list[LinkEvent]``: decode bytes from
  the vehicle; ``source`` is the UDP sender's address (``None`` for a byte stream's one peer).
  Frames are cut by the project's one framer (:class:`companion.mavlink.framing.Framer`, with
  pymavlink's recovery after bad bytes). Garbage, bad CRC, bad signatures, unknown ids, our own
  echoes and frames from other systems are dropped and counted in ``ep.stats`` (never raised).
  A stream transport (TCP, serial) passes ``datagram=False`` so frames split across reads are
  reassembled.
* ``ep.handle_timer(now_s) -> list[LinkEvent]``: heartbeats due, command re-sends / failures,
  link loss. Call it when ``ep.get_timer()`` (an absolute time, same clock as ``now_s``) is
  reached.
* ``ep.datagrams_to_send(now_s) -> list[bytes]``: frames to transmit (also runs the timers;
  events they raise are returned by the next ``feed``/``handle_timer``).
* ``ep.send_command(spec, now_s, supersede=False) -> int`` (see :mod:`companion.link.commands`),
  ``ep.send_message(msg)``, ``ep.send_position_target(target, now_s)``
  (SET_POSITION_TARGET_GLOBAL_INT), ``ep.send_named_value_float(name, value, now_s)``,
  ``ep.send_statustext(text, severity)``, ``ep.request_telemetry(now_s)``.
* ``ep.destination``: the source everything we send is for (the locked vehicle; ``None``
  before the first lock); ``ep.lock`` (:class:`~companion.link.lock.VehicleLock`).

Vehicle lock (:mod:`companion.link.lock`): the endpoint locks to the first (source, sysid,
component) sending an autopilot HEARTBEAT; frames claiming that system id from elsewhere are
dropped, counted in ``stats.spoofed`` and reported as
:class:`~companion.link.notices.VehicleSpoofed` (rate-limited); the lock is released when the
link is lost. Signing mistakes are reported as :class:`~companion.link.notices.SigningProblem`
(:mod:`companion.link.signing_watch`).

Events: :class:`MessageReceived` (every accepted frame, with the pymavlink message), the link
health events of :mod:`companion.link.health` (``LinkEstablished``, ``LinkLost``,
``LinkRecovered`` with the :class:`~companion.link.health.LinkGap`), the command events of
:mod:`companion.link.commands` and the notices of :mod:`companion.link.notices`.

Identity: MAV_TYPE_ONBOARD_CONTROLLER, component 191 (MAV_COMP_ID_ONBOARD_COMPUTER), with the
vehicle's system id (``vehicle_sysid=0`` adopts the first autopilot heard; until then we use
system id 1). HEARTBEAT at 1 Hz. On link establishment and after every recovery the endpoint
asks for ``config.telemetry`` with SET_MESSAGE_INTERVAL.

Signing (MAVLink 2): with ``sign_key_hex`` (64 hex digits) every frame out is signed and every
frame in must carry a valid signature with a timestamp newer than the last one accepted on its
stream (unless ``allow_unsigned``). The signature is checked here *before* any state is
changed, so forged frames cannot poison the replay window. ``signing_epoch_unix_s`` is the Unix
time at ``now_s == 0`` (the edge passes ``time.time() - time.monotonic()``); signing timestamps
are 10 µs units since 2015-01-01 as the spec requires.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any

from companion.link import commands as cmds
from companion.link.health import (
    HealthEvent,
    HealthSnapshot,
    LinkEstablished,
    LinkHealth,
    LinkLost,
    LinkRecovered,
)
from companion.link.lock import VehicleLock
from companion.link.notices import LinkNotice
from companion.link.setpoints import PositionTarget, position_target_message
from companion.link.signing_watch import SigningWatch
from companion.mavlink.dialect import mavlink2
from companion.mavlink.framing import Framer

__all__ = [
    "COMPANION_COMPONENT_ID",
    "DEFAULT_TELEMETRY",
    "EndpointConfig",
    "EndpointStats",
    "LinkEvent",
    "MavlinkEndpoint",
    "MessageReceived",
    "SigningError",
    "parse_sign_key",
]

COMPANION_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
SIGNING_EPOCH_UNIX_S = 1420070400.0  # 2015-01-01T00:00:00Z
STX_V2 = 0xFD
IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13

DEFAULT_TELEMETRY: tuple[tuple[int, float], ...] = (
    (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, 1.0),
    (mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS, 2.0),
    (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 4.0),
    (mavlink2.MAVLINK_MSG_ID_VFR_HUD, 4.0),
    (mavlink2.MAVLINK_MSG_ID_ATTITUDE, 10.0),
    (mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU, 10.0),
    (mavlink2.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, 4.0),
    (mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 4.0),
    (mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE, 2.0),
)
"""(message id, Hz) the companion asks for: the inputs of ``companion.features.window``
(LOCAL_POSITION_NED, ATTITUDE, HIGHRES_IMU, SCALED_PRESSURE, NAV_CONTROLLER_OUTPUT, SYS_STATUS,
BATTERY_STATUS) plus GLOBAL_POSITION_INT and VFR_HUD for navigation and speed."""


class SigningError(ValueError):
    """The signing key is malformed."""


def parse_sign_key(text: str) -> bytes:
    """A 32-byte MAVLink 2 signing key from 64 hex digits (raises :class:`SigningError`)."""
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise SigningError("signing key must be hexadecimal (64 hex digits)") from None
    if len(key) != 32:
        raise SigningError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


@dataclass(frozen=True, slots=True)
class EndpointConfig:
    """Settings of one companion↔vehicle link.

    Attributes
    ----------
    vehicle_sysid : int
        The vehicle's system id (also ours); 0 adopts the first autopilot heard.
    component_id : int
        Our component id (191, MAV_COMP_ID_ONBOARD_COMPUTER).
    heartbeat_interval_s : float
        HEARTBEAT period (1 Hz).
    lost_after_s : float
        Link declared lost after this much heartbeat silence (3 s).
    sign_key_hex : str | None
        MAVLink 2 signing key as 64 hex digits, or None for no signing.
    signing_link_id : int
        Our signing link id (0..255).
    allow_unsigned : bool
        With a key: still accept unsigned frames (counted).
    signing_epoch_unix_s : float
        Unix time at ``now_s == 0``, for signing timestamps.
    telemetry : tuple[tuple[int, float], ...]
        Message ids and rates requested with SET_MESSAGE_INTERVAL when the link comes up.
    accept_other_systems : bool
        Pass on frames from systems other than the vehicle (otherwise dropped and counted).
    command_timeout_s, command_retries, in_progress_timeout_s : float, int, float
        Command sender settings (MAVSDK defaults).
    """

    vehicle_sysid: int = 0
    component_id: int = COMPANION_COMPONENT_ID
    heartbeat_interval_s: float = 1.0
    lost_after_s: float = 3.0
    sign_key_hex: str | None = field(default=None, repr=False)
    signing_link_id: int = 0
    allow_unsigned: bool = False
    signing_epoch_unix_s: float = 0.0
    telemetry: tuple[tuple[int, float], ...] = DEFAULT_TELEMETRY
    accept_other_systems: bool = False
    command_timeout_s: float = cmds.DEFAULT_TIMEOUT_S
    command_retries: int = cmds.DEFAULT_RETRIES
    in_progress_timeout_s: float = cmds.DEFAULT_IN_PROGRESS_TIMEOUT_S


@dataclass(slots=True)
class EndpointStats:
    """Counters of the receive and transmit paths (bad input is counted, never raised)."""

    bytes_in: int = 0
    frames_in: int = 0
    skipped_bytes: int = 0
    bad_frames: int = 0
    bad_signature: int = 0
    unsigned_rejected: int = 0
    unsigned_accepted: int = 0
    replayed_signature: int = 0
    unknown_msgid: int = 0
    other_system: int = 0
    spoofed: int = 0
    """Frames claiming the locked vehicle's system id from another source (dropped)."""
    echoes: int = 0
    frames_out: int = 0
    bytes_out: int = 0


@dataclass(frozen=True, slots=True)
class MessageReceived:
    """One accepted MAVLink message from the vehicle side."""

    message: Any  # pymavlink MAVLink_message (untyped library)
    sysid: int
    compid: int
    at_s: float

    @property
    def type(self) -> str:
        """Message name, e.g. ``"BATTERY_STATUS"``."""
        return str(self.message.get_type())


LinkEvent = MessageReceived | HealthEvent | cmds.CommandEvent | LinkNotice


class MavlinkEndpoint:
    """The companion's end of the vehicle link, over pymavlink's generated ``MAVLink`` class
    (the project's one dialect, :mod:`companion.mavlink.dialect`).

    Parameters
    ----------
    config : EndpointConfig
        Link settings.
    """

    def __init__(self, config: EndpointConfig | None = None) -> None:
        self.config = config or EndpointConfig()
        c = self.config
        if not 0 <= c.vehicle_sysid <= 255 or not 1 <= c.component_id <= 255:
            raise ValueError("system id must be 0..255 and component id 1..255")
        if c.heartbeat_interval_s <= 0:
            raise ValueError("heartbeat_interval_s must be positive")
        self._key = parse_sign_key(c.sign_key_hex) if c.sign_key_hex else None
        sysid = c.vehicle_sysid or 1
        self._tx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=c.component_id)
        self._rx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=c.component_id)
        if self._key is not None:
            self._tx.signing.secret_key = self._key
            self._tx.signing.link_id = c.signing_link_id & 0xFF
            self._tx.signing.sign_outgoing = True
        self.health = LinkHealth(c.vehicle_sysid, c.lost_after_s, (sysid, c.component_id))
        self.commands = cmds.CommandSender(
            c.command_timeout_s, c.command_retries, c.in_progress_timeout_s
        )
        self.stats = EndpointStats()
        self._framer = Framer()
        self._out: list[bytes] = []
        self._events: list[LinkEvent] = []
        self._next_hb_s: float | None = None
        self._t0_s: float | None = None
        self._sig_streams: dict[tuple[int, int, int], int] = {}
        self._now_s = float("-inf")
        self.lock = VehicleLock()
        self.signing_watch = SigningWatch(self._key is not None)
        self._source: Hashable | None = None

    # ------------------------------------------------------------------ identity
    @property
    def sysid(self) -> int:
        """Our system id (the vehicle's once known)."""
        return int(self._tx.srcSystem)

    @property
    def destination(self) -> Hashable | None:
        """The source our frames are for: the locked vehicle (after a loss, the last locked
        one until another locks); ``None`` before the first lock."""
        return self.lock.destination

    @property
    def mav(self) -> Any:
        """The pymavlink ``MAVLink`` object, for its ``*_encode`` message builders."""
        return self._tx

    def _adopt(self, sysid: int) -> None:
        self._tx.srcSystem = sysid
        self._rx.srcSystem = sysid
        self.health.own_ids = (sysid, self.config.component_id)

    def _clock(self, now_s: float) -> None:
        if now_s > self._now_s:
            self._now_s = now_s
        if self._t0_s is None:
            self._t0_s = now_s
            self._next_hb_s = now_s

    def time_boot_ms(self, now_s: float) -> int:
        """Milliseconds since this endpoint first saw the clock (for ``time_boot_ms`` fields)."""
        self._clock(now_s)
        assert self._t0_s is not None
        return max(0, int((now_s - self._t0_s) * 1000)) & 0xFFFFFFFF

    # ------------------------------------------------------------------ receive
    def feed(
        self,
        data: bytes,
        now_s: float,
        *,
        datagram: bool = True,
        source: Hashable | None = None,
    ) -> list[LinkEvent]:
        """Decode bytes from the link.

        Parameters
        ----------
        data : bytes
            One datagram (``datagram=True``) or a chunk of a byte stream.
        now_s : float
            Current time, seconds (monotonic).
        datagram : bool
            True when ``data`` holds whole frames (UDP): an incomplete frame at the end is
            discarded instead of waiting for more bytes.
        source : hashable, optional
            Where ``data`` came from (the UDP sender's address); ``None`` for the one peer of a
            byte stream. The vehicle lock compares it (:mod:`companion.link.lock`).

        Returns
        -------
        list[LinkEvent]
            Decoded messages and any health / command events (including those raised by
            timers since the last call).
        """
        self._clock(now_s)
        self._advance(now_s)
        self._source = source
        self.stats.bytes_in += len(data)
        fr = self._framer
        skipped, bad = fr.garbage_bytes + fr.discarded_bytes, fr.bad_frames
        frames = fr.feed(data, datagram=datagram)
        self.stats.skipped_bytes += fr.garbage_bytes + fr.discarded_bytes - skipped
        self.stats.bad_frames += fr.bad_frames - bad
        for f in frames:
            frame = bytearray(f.raw)
            msg = self._decode(frame)
            if msg is None:
                continue
            if isinstance(msg, mavlink2.MAVLink_unknown):
                self.stats.unknown_msgid += 1
                continue
            self._accept(frame, msg, now_s, source)
        return self._take_events()

    def reset_stream(self) -> None:
        """Forget a partial frame (a stream transport reconnected)."""
        self.stats.skipped_bytes += self._framer.reset()

    def _decode(self, frame: bytearray) -> Any:
        """Check signature and CRC; returns the message or None (counted)."""
        signed = frame[0] == STX_V2 and bool(frame[2] & IFLAG_SIGNED)
        if self._key is not None:
            if signed:
                return self._check_signed(frame)
            if not self.config.allow_unsigned:
                # verify the CRC first so line noise is not counted as an attack
                if self._raw_decode(frame) is not None:
                    self.stats.unsigned_rejected += 1
                    if self._of_vehicle(frame):
                        self._events.extend(
                            self.signing_watch.on_unsigned_rejected(
                                self._source, self.health.up, self._now_s
                            )
                        )
                return None
            else:
                self.stats.unsigned_accepted += 1
        return self._raw_decode(frame)

    def _of_vehicle(self, frame: bytearray) -> bool:
        """The frame claims the vehicle's system id (any, before one is known)."""
        vehicle = self.health.vehicle_sysid
        sysid = int(frame[5] if frame[0] == STX_V2 else frame[3])
        return vehicle == 0 or sysid == vehicle

    def _raw_decode(self, frame: bytearray) -> Any:
        try:
            msg = self._rx.decode(bytearray(frame))
        except Exception:  # pymavlink raises MAVError and, on odd input, others
            self.stats.bad_frames += 1
            return None
        return msg

    def _check_signed(self, frame: bytearray) -> Any:
        """Verify a signed frame (signature, then replay window, then CRC); message or None."""
        assert self._key is not None
        if len(frame) < 12 + SIGNATURE_LEN:
            self.stats.bad_signature += 1
            return None
        link_id = frame[-13]
        tlow, thigh = struct.unpack("<IH", frame[-12:-6])
        timestamp = tlow + (thigh << 32)
        digest = hashlib.sha256(self._key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(frame[-6:])):
            self.stats.bad_signature += 1
            if self._of_vehicle(frame):
                self._events.extend(
                    self.signing_watch.on_bad_signature(self._source, self.health.up, self._now_s)
                )
            return None
        stream = (link_id, frame[5], frame[6])
        last = self._sig_streams.get(stream)
        if last is not None and timestamp <= last:
            self.stats.replayed_signature += 1
            return None
        msg = self._raw_decode(frame)
        if msg is None:
            return None
        self._sig_streams[stream] = timestamp
        self._tx.signing.timestamp = max(int(self._tx.signing.timestamp), timestamp)
        return msg

    def _accept(self, frame: bytearray, msg: Any, now_s: float, source: Hashable | None) -> None:
        sysid = int(frame[5] if frame[0] == STX_V2 else frame[3])
        compid = int(frame[6] if frame[0] == STX_V2 else frame[4])
        seq = int(frame[4] if frame[0] == STX_V2 else frame[2])
        if sysid == self.sysid and compid == self.config.component_id:
            self.stats.echoes += 1
            return
        mtype = msg.get_type()
        is_hb = mtype == "HEARTBEAT"
        from_ap = bool(is_hb and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID)
        vehicle = self.health.vehicle_sysid
        if vehicle and sysid != vehicle and not self.config.accept_other_systems:
            self.stats.other_system += 1
            return
        lock = self.lock
        if lock.is_spoof(source, sysid, compid, from_ap, now_s):
            self.stats.spoofed += 1
            self._events.extend(lock.check(now_s))
            return
        if from_ap and not lock.is_locked and sysid == (vehicle or sysid):
            lock.acquire(source, sysid, compid)
        self.stats.frames_in += 1
        # only the locked vehicle's own heartbeat keeps the link up
        vehicle_hb = is_hb and from_ap and lock.holds(source, sysid, compid)
        for ev in self.health.on_message(sysid, compid, seq, vehicle_hb, now_s):
            if isinstance(ev, LinkEstablished) and self.config.vehicle_sysid == 0:
                self._adopt(ev.sysid)
            self._events.append(ev)
            if isinstance(ev, LinkEstablished | LinkRecovered):
                self.signing_watch.on_link_up()
                self.request_telemetry(now_s)
        if sysid == self.health.vehicle_sysid:
            signed = frame[0] == STX_V2 and bool(frame[2] & IFLAG_SIGNED)
            self._events.extend(self.signing_watch.on_vehicle_frame(signed, now_s))
        self._events.append(MessageReceived(msg, sysid, compid, now_s))
        if mtype == "COMMAND_ACK" and sysid == self.health.vehicle_sysid:
            tgt_sys = int(getattr(msg, "target_system", 0))
            tgt_comp = int(getattr(msg, "target_component", 0))
            if tgt_sys in (0, self.sysid) and tgt_comp in (0, self.config.component_id):
                progress = int(getattr(msg, "progress", 0))
                self.signing_watch.on_command_answered()
                self._events.extend(
                    self.commands.on_ack(int(msg.command), int(msg.result), progress, now_s)
                )
                self._flush_commands(now_s)

    # ------------------------------------------------------------------ timers
    def _advance(self, now_s: float) -> None:
        self._clock(now_s)
        for hev in self.health.check(now_s):
            if isinstance(hev, LinkLost):
                self.lock.release()  # the vehicle may come back from another address
            self._events.append(hev)
        self._events.extend(self.lock.check(now_s))
        for cev in self.commands.poll(now_s):
            self._events.append(cev)
            if isinstance(cev, cmds.CommandFailed) and cev.result is None:
                self._events.extend(self.signing_watch.on_command_timeout(now_s))
        self._flush_commands(now_s)
        if self._next_hb_s is not None and now_s >= self._next_hb_s:
            self._send_heartbeat()
            period = self.config.heartbeat_interval_s
            self._next_hb_s += period
            if self._next_hb_s <= now_s:  # we were asleep: do not burst
                self._next_hb_s = now_s + period

    def _take_events(self) -> list[LinkEvent]:
        events, self._events = self._events, []
        return events

    def handle_timer(self, now_s: float) -> list[LinkEvent]:
        """Run due timers (heartbeat, command retries, link-loss check)."""
        self._advance(now_s)
        return self._take_events()

    def get_timer(self) -> float | None:
        """Absolute time at which :meth:`handle_timer` should next run."""
        candidates = [
            t
            for t in (
                self._next_hb_s,
                self.health.deadline_s(),
                self.commands.deadline_s(),
                self.lock.deadline_s(),
            )
            if t is not None
        ]
        return min(candidates) if candidates else None

    def datagrams_to_send(self, now_s: float) -> list[bytes]:
        """Frames to transmit now (runs due timers first)."""
        self._advance(now_s)
        out, self._out = self._out, []
        return out

    # ------------------------------------------------------------------ transmit
    def _sign_clock(self) -> None:
        if self._key is None or self._t0_s is None:
            return
        now_unix = self.config.signing_epoch_unix_s + self._now_s
        ts = int((now_unix - SIGNING_EPOCH_UNIX_S) * 1e5)
        if ts > self._tx.signing.timestamp:
            self._tx.signing.timestamp = ts

    def send_message(self, msg: Any, now_s: float | None = None) -> None:
        """Encode ``msg`` (a pymavlink message object) and queue it for transmission."""
        if now_s is not None:
            self._clock(now_s)
        self._sign_clock()
        data = msg.pack(self._tx)
        self._tx.seq = (self._tx.seq + 1) % 256
        self.stats.frames_out += 1
        self.stats.bytes_out += len(data)
        self._out.append(bytes(data))

    def _send_heartbeat(self) -> None:
        msg = self._tx.heartbeat_encode(
            mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
            mavlink2.MAV_AUTOPILOT_INVALID,
            0,
            0,
            mavlink2.MAV_STATE_ACTIVE,
        )
        self.send_message(msg)

    def _flush_commands(self, now_s: float) -> None:
        for out in self.commands.take_outgoing():
            spec = out.spec
            tsys = spec.target_system or self.health.vehicle_sysid or self.sysid
            tcomp = spec.target_component or 1
            p = spec.params
            if spec.use_int:
                x, y = spec.int_xy()
                msg = self._tx.command_int_encode(
                    tsys, tcomp, spec.frame, spec.command, 0, 0, p[0], p[1], p[2], p[3], x, y, p[6]
                )
            else:
                msg = self._tx.command_long_encode(
                    tsys, tcomp, spec.command, out.confirmation & 0xFF, *p
                )
            self.send_message(msg, now_s)

    def send_command(self, spec: cmds.CommandSpec, now_s: float, *, supersede: bool = False) -> int:
        """Send a command with retries; returns the handle used in its events."""
        self._clock(now_s)
        handle = self.commands.submit(spec, now_s, supersede=supersede)
        self._flush_commands(now_s)
        return handle

    def send_position_target(self, target: PositionTarget, now_s: float) -> None:
        """Queue a SET_POSITION_TARGET_GLOBAL_INT to the vehicle (component 1)."""
        tsys = self.health.vehicle_sysid or self.sysid
        boot_ms = self.time_boot_ms(now_s)
        self.send_message(position_target_message(target, tsys, 1, boot_ms), now_s)

    def request_telemetry(self, now_s: float) -> list[int]:
        """SET_MESSAGE_INTERVAL for every entry of ``config.telemetry``; returns the handles."""
        return [
            self.send_command(cmds.set_message_interval(mid, hz), now_s)
            for mid, hz in self.config.telemetry
        ]

    def send_named_value_float(self, name: str, value: float, now_s: float) -> None:
        """NAMED_VALUE_FLOAT (name ≤ 10 characters), e.g. ``TTF``, ``UPTIME``, ``SPEED_CMD``."""
        raw = name.encode("ascii", "replace")[:10]
        msg = self._tx.named_value_float_encode(self.time_boot_ms(now_s), raw, float(value))
        self.send_message(msg, now_s)

    def send_statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT (truncated to 50 characters)."""
        raw = text.encode("utf-8", "replace")[:50]
        self.send_message(self._tx.statustext_encode(severity, raw))

    def snapshot(self, now_s: float) -> HealthSnapshot:
        """Link health at ``now_s``."""
        return self.health.snapshot(now_s)
