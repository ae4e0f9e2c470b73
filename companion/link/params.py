"""The MAVLink parameter protocol, client side, sans-IO: :class:`ParamClient`.

What it does (MAVLink "Parameter Protocol", mavlink.io/en/services/parameter.html):

* **read by name**: PARAM_REQUEST_READ with ``param_index = -1`` and the name in ``param_id``
  (16 characters, NUL-padded); the vehicle answers with PARAM_VALUE. A PARAM_VALUE matches when
  it comes from the target system and component and its ``param_id`` (NULs stripped) is the
  name; any PARAM_VALUE carrying a wanted name counts (ArduPilot sends ~30 unsolicited ones at
  boot, and a changed value is broadcast to every link);
* **retries**: no reply within ``timeout_s`` re-sends the request, up to ``retries`` times, then
  the name is given up (:class:`ParamFailed`, ``"no PARAM_VALUE"``). QGroundControl and MAVSDK
  do the same (re-request a missing parameter after a timeout);
* **set with read-back**: PARAM_SET with the value encoded for the parameter's type; the
  vehicle answers with PARAM_VALUE holding the value it now has (the protocol: "whether
  successful or not"). Equal at float32 precision: :class:`ParamSetDone`; another value:
  :class:`ParamSetDone` with ``accepted=False`` (refused, or clamped); no answer: re-sent, then
  :class:`ParamFailed`. A set needs the parameter's type, so an unknown one is read first;
* **typed values**: ``param_value`` is a float on the wire. ArduPilot sends an integer
  parameter's *value* as that float (C cast, ``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST``:
  INT16 500 is 500.0); PX4 copies the integer's *bytes* into the float
  (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``: INT32 4 is the float whose bytes are
  ``04 00 00 00``, about 5.6e-45) — MAVROS's ``param.cpp`` decodes the union for PX4 and casts for
  ArduPilot, MAVSDK reads the capability bit. :func:`decode_value`/:func:`encode_value` do both;
  64-bit types and unknown ``param_type`` values cannot travel in a float and are dropped and
  counted (``bad_type``), as are NaN/inf REAL32 values (``bad_value``).

The client never reads a clock: every call takes ``now_s`` (any monotonic seconds); it returns
events, and the messages to send collect in :meth:`ParamClient.take_outgoing` (pymavlink message
objects for the edge's encoder).

Examples
--------
>>> c = ParamClient(target_system=1, bytewise=False)
>>> c.read(["WPNAV_SPEED"], now_s=0.0)
>>> [m.get_type() for m in c.take_outgoing()]
['PARAM_REQUEST_READ']
>>> from companion.mavlink.dialect import mavlink2 as M
>>> pv = M.MAVLink_param_value_message(b"WPNAV_SPEED", 500.0, M.MAV_PARAM_TYPE_REAL32, 1179, 3)
>>> c.on_message(pv, sysid=1, compid=1, now_s=0.2)
[ParamReceived(name='WPNAV_SPEED', value=500.0, param_type=9)]
>>> c.values["WPNAV_SPEED"]
500.0
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Final

from companion.mavlink.dialect import mavlink2 as M

__all__ = [
    "ParamClient",
    "ParamEvent",
    "ParamFailed",
    "ParamReceived",
    "ParamSetDone",
    "decode_value",
    "encode_value",
]

_INT_FORMATS: Final[dict[int, str]] = {
    M.MAV_PARAM_TYPE_UINT8: "<B",
    M.MAV_PARAM_TYPE_INT8: "<b",
    M.MAV_PARAM_TYPE_UINT16: "<H",
    M.MAV_PARAM_TYPE_INT16: "<h",
    M.MAV_PARAM_TYPE_UINT32: "<I",
    M.MAV_PARAM_TYPE_INT32: "<i",
}
"""The integer types a float can carry, and their little-endian layouts (bytewise encoding)."""
_SIZES: Final[dict[str, int]] = {"<B": 1, "<b": 1, "<H": 2, "<h": 2, "<I": 4, "<i": 4}
REAL32: Final = M.MAV_PARAM_TYPE_REAL32


class ParamTypeError(ValueError):
    """A ``param_type`` a float cannot carry (64-bit, REAL64, unknown)."""


def decode_value(wire: float, param_type: int, *, bytewise: bool) -> float:
    """The value a PARAM_VALUE's float means for ``param_type``.

    Raises :class:`ParamTypeError` for a type a float cannot carry and ``ValueError`` for a
    non-finite REAL32 or an integer type whose C-cast value is not an integer in range.

    Examples
    --------
    >>> decode_value(500.0, M.MAV_PARAM_TYPE_INT16, bytewise=False)  # ArduPilot
    500.0
    >>> wire = struct.unpack("<f", struct.pack("<i", 4))[0]
    >>> decode_value(wire, M.MAV_PARAM_TYPE_INT32, bytewise=True)  # PX4
    4.0
    >>> decode_value(12.5, M.MAV_PARAM_TYPE_REAL32, bytewise=True)
    12.5
    """
    if param_type == REAL32:
        if not math.isfinite(wire):
            raise ValueError(f"REAL32 value {wire!r} is not finite")
        return float(struct.unpack("<f", struct.pack("<f", wire))[0])
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise ParamTypeError(f"param_type {param_type} cannot travel in a float")
    if bytewise:
        raw = struct.pack("<f", wire)[: _SIZES[fmt]]
        return float(struct.unpack(fmt, raw)[0])
    if not math.isfinite(wire) or wire != round(wire):
        raise ValueError(f"integer parameter sent as {wire!r}")
    lo, hi = _int_range(fmt)
    if not lo <= wire <= hi:
        raise ValueError(f"integer parameter {wire!r} outside its type")
    return float(wire)


def encode_value(value: float, param_type: int, *, bytewise: bool) -> float:
    """The float a PARAM_SET carries for ``value`` of ``param_type`` (inverse of
    :func:`decode_value`).

    Examples
    --------
    >>> encode_value(4, M.MAV_PARAM_TYPE_INT32, bytewise=False)
    4.0
    >>> w = encode_value(4, M.MAV_PARAM_TYPE_INT32, bytewise=True)
    >>> struct.pack("<f", w)
    b'\\x04\\x00\\x00\\x00'
    """
    if param_type == REAL32:
        return float(value)
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise ParamTypeError(f"param_type {param_type} cannot travel in a float")
    lo, hi = _int_range(fmt)
    n = round(value)
    if not lo <= n <= hi:
        raise ValueError(f"{value!r} outside the parameter's integer type")
    if not bytewise:
        return float(n)
    raw = struct.pack(fmt, n).ljust(4, b"\x00")
    return float(struct.unpack("<f", raw)[0])


def _int_range(fmt: str) -> tuple[int, int]:
    bits = 8 * _SIZES[fmt]
    if fmt[1].isupper():
        return 0, 2**bits - 1
    return -(2 ** (bits - 1)), 2 ** (bits - 1) - 1


def _same_f32(a: float, b: float) -> bool:
    return struct.pack("<f", a) == struct.pack("<f", b)


# --- events ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamReceived:
    """A wanted parameter's value arrived (decoded for its type)."""

    name: str
    value: float
    param_type: int


@dataclass(frozen=True)
class ParamSetDone:
    """A PARAM_SET was answered: ``value`` is what the vehicle now holds."""

    name: str
    requested: float
    value: float
    accepted: bool


@dataclass(frozen=True)
class ParamFailed:
    """A read or set gave up after its retries (``reason`` is one line)."""

    name: str
    reason: str
    setting: float | None = None


ParamEvent = ParamReceived | ParamSetDone | ParamFailed


@dataclass
class _Pending:
    """One name in flight: ``stage`` is ``read``, ``type`` (read before a set) or ``set``."""

    stage: str
    sent_s: float
    attempts: int
    set_value: float | None = None


@dataclass
class ParamCounters:
    """What the client dropped or re-sent."""

    bad_type: int = 0
    bad_value: int = 0
    other_sender: int = 0
    retries: int = 0
    gave_up: int = 0
    notes: list[str] = field(default_factory=list)


class ParamClient:
    """Read and set one vehicle component's parameters by name (see the module's notes).

    Parameters
    ----------
    target_system, target_component : int
        The vehicle's autopilot (component 1).
    bytewise : bool
        PX4's integer encoding (else ArduPilot's C cast); may be changed once the autopilot's
        identity is known, before the first read.
    timeout_s : float
        Wait for a PARAM_VALUE before re-sending (monotonic seconds).
    retries : int
        Re-sends before a name is given up.
    """

    def __init__(
        self,
        target_system: int,
        target_component: int = 1,
        *,
        bytewise: bool = False,
        timeout_s: float = 1.0,
        retries: int = 3,
    ) -> None:
        if not timeout_s > 0.0 or retries < 0:
            raise ValueError("timeout_s must be positive and retries >= 0")
        self.target_system = target_system
        self.target_component = target_component
        self.bytewise = bytewise
        self.timeout_s = timeout_s
        self.retries = retries
        self.values: dict[str, float] = {}
        """Every wanted parameter's latest value."""
        self.types: dict[str, int] = {}
        self.counters = ParamCounters()
        self._pending: dict[str, _Pending] = {}
        self._out: list[Any] = []
        self._mav = M.MAVLink(None, srcSystem=255, srcComponent=191)

    # ------------------------------------------------------------------ requests
    @property
    def busy(self) -> bool:
        """A read or set is waiting for its answer."""
        return bool(self._pending)

    def read(self, names: Iterable[str], now_s: float) -> None:
        """Ask for each name (already pending ones are not asked twice)."""
        for name in names:
            _check_name(name)
            if name not in self._pending:
                self._pending[name] = _Pending("read", now_s, 1)
                self._send_read(name)

    def set(self, name: str, value: float, now_s: float) -> None:
        """Set ``name`` to ``value`` and read it back; a name of unknown type is read first."""
        _check_name(name)
        if not math.isfinite(value):
            raise ValueError(f"{name}: cannot set {value!r}")
        known = name in self.types
        self._pending[name] = _Pending("set" if known else "type", now_s, 1, float(value))
        if known:
            self._send_set(name, float(value))
        else:
            self._send_read(name)

    def take_outgoing(self) -> list[Any]:
        """The messages to send now (drained)."""
        out, self._out = self._out, []
        return out

    # ------------------------------------------------------------------ input
    def on_message(self, m: Any, sysid: int, compid: int, now_s: float) -> list[ParamEvent]:
        """Fold one received message in (anything but PARAM_VALUE is ignored)."""
        if m.get_type() != "PARAM_VALUE":
            return []
        name = _param_name(m.param_id)
        wanted = name in self._pending or name in self.values
        if not wanted:
            return []
        if sysid != self.target_system or compid != self.target_component:
            self.counters.other_sender += 1
            return []
        try:
            value = decode_value(float(m.param_value), int(m.param_type), bytewise=self.bytewise)
        except ParamTypeError as exc:
            self.counters.bad_type += 1
            self.counters.notes.append(f"{name}: {exc}")
            return []
        except ValueError as exc:
            self.counters.bad_value += 1
            self.counters.notes.append(f"{name}: {exc}")
            return []
        self.values[name] = value
        self.types[name] = int(m.param_type)
        p = self._pending.get(name)
        if p is None or p.stage == "read":
            self._pending.pop(name, None)
            return [ParamReceived(name, value, int(m.param_type))]
        assert p.set_value is not None
        if p.stage == "type":  # the read before the set: now the type is known
            p.stage, p.attempts, p.sent_s = "set", 1, now_s
            self._send_set(name, p.set_value)
            return [ParamReceived(name, value, int(m.param_type))]
        target = self._encoded_back(name, p.set_value)
        del self._pending[name]
        return [ParamSetDone(name, p.set_value, value, _same_f32(value, target))]

    def poll(self, now_s: float) -> list[ParamEvent]:
        """Re-send what timed out; give up after the retries."""
        events: list[ParamEvent] = []
        for name, p in list(self._pending.items()):
            if now_s - p.sent_s < self.timeout_s:
                continue
            if p.attempts > self.retries:
                del self._pending[name]
                self.counters.gave_up += 1
                what = "PARAM_SET read-back" if p.stage == "set" else "PARAM_VALUE"
                events.append(ParamFailed(name, f"no {what} after {p.attempts} tries", p.set_value))
                continue
            p.attempts += 1
            p.sent_s = now_s
            self.counters.retries += 1
            if p.stage == "set":
                assert p.set_value is not None
                self._send_set(name, p.set_value)
            else:
                self._send_read(name)
        return events

    # ------------------------------------------------------------------ wire
    def _encoded_back(self, name: str, value: float) -> float:
        """What the vehicle's PARAM_VALUE decodes to once it holds ``value``."""
        t = self.types[name]
        if t == REAL32:
            return float(struct.unpack("<f", struct.pack("<f", value))[0])
        return float(round(value))

    def _send_read(self, name: str) -> None:
        self._out.append(
            self._mav.param_request_read_encode(
                self.target_system, self.target_component, name.encode("ascii"), -1
            )
        )

    def _send_set(self, name: str, value: float) -> None:
        t = self.types[name]
        wire = encode_value(value, t, bytewise=self.bytewise)
        self._out.append(
            self._mav.param_set_encode(
                self.target_system, self.target_component, name.encode("ascii"), wire, t
            )
        )


def _check_name(name: str) -> None:
    if not 1 <= len(name) <= 16 or not name.isascii() or "\x00" in name:
        raise ValueError(f"a parameter name has 1-16 ASCII characters, got {name!r}")


def _param_name(raw: Any) -> str:
    """``param_id`` as text: NUL-terminated unless all 16 characters are used."""
    if isinstance(raw, bytes):
        return raw.split(b"\x00", 1)[0].decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]
