"""The one connection-string grammar of the project (pure: text in, :class:`Endpoint` out).

Every command that opens a MAVLink link (``companion run --vehicle``, the companion's ``gcs``
setting, ``groundlink monitor/record --listen``, ``groundlink replay --forward``) parses its
string here. The forms are the ones MAVProxy (``--master``/``--out``, mavutil) and MAVSDK
(``add_any_connection``) users type:

====================================  ==========  ==================================================
Form (who writes it)                  scheme      Meaning
====================================  ==========  ==================================================
``udpin:HOST:PORT`` (MAVProxy)        ``udpin``   UDP listen on HOST:PORT; reply to last sender
``udp:HOST:PORT`` (MAVProxy)          ``udpin``   same (mavutil's ``udp:`` listens)
``udp://HOST:PORT`` (MAVSDK)          ``udpin``   same; ``udp://:14540`` listens on every interface
``udpin://HOST:PORT`` (MAVSDK 2)      ``udpin``   same
``udpout:HOST:PORT`` (MAVProxy)       ``udpout``  send UDP to HOST:PORT (local port from the OS)
``udpout://HOST:PORT`` (MAVSDK 2)     ``udpout``  same
``udpbcast:HOST:PORT`` (MAVProxy)     ``udpout``  same (sent to the given address)
``tcp:HOST:PORT`` (MAVProxy)          ``tcp``     connect to a TCP server (a byte stream)
``tcp://HOST:PORT`` (MAVSDK)          ``tcp``     same
``tcpout://HOST:PORT`` (MAVSDK 2)     ``tcp``     same
``tcpin:HOST:PORT`` (MAVProxy)        ``tcpin``   accept TCP clients on HOST:PORT
``tcpin://HOST:PORT`` (MAVSDK 2)      ``tcpin``   same
``serial:/dev/X:BAUD`` (MAVSDK)       ``serial``  serial device at BAUD (default 57600)
``serial:///dev/X:BAUD`` (MAVSDK)     ``serial``  same
``/dev/X,BAUD`` or ``/dev/X``         ``serial``  same (MAVProxy ``--master``)
``COM3,57600`` or ``COM3``            ``serial``  same (MAVProxy on Windows)
====================================  ==========  ==================================================

Schemes are case-insensitive; an IPv6 host goes in brackets (``udpin:[::1]:14550``). Port 0 (the
OS picks a free port) is allowed where we listen (``udpin``, ``tcpin``); an empty host there
means every interface (``0.0.0.0``). Anything else raises :class:`EndpointError` with one line
naming what is wrong. Whether an edge can *open* a kind is the edge's business (serial links are
parsed here but refused by the current edges with a one-line error).

Examples
--------
>>> parse_endpoint("udpin:0.0.0.0:14550")
Endpoint(scheme='udpin', host='0.0.0.0', port=14550, device='', baud=0)
>>> parse_endpoint("udp://:14540")
Endpoint(scheme='udpin', host='0.0.0.0', port=14540, device='', baud=0)
>>> str(parse_endpoint("udpout://127.0.0.1:14551"))
'udpout:127.0.0.1:14551'
>>> parse_endpoint("tcp://localhost:5760").is_datagram
False
>>> str(parse_endpoint("tcpin:127.0.0.1:0"))
'tcpin:127.0.0.1:0'
>>> parse_endpoint("serial:///dev/ttyACM0:115200")
Endpoint(scheme='serial', host='', port=0, device='/dev/ttyACM0', baud=115200)
>>> str(parse_endpoint("/dev/ttyUSB0,921600"))
'serial:/dev/ttyUSB0:921600'
>>> parse_endpoint("COM3").baud
57600
>>> parse_endpoint("udpout:10.0.0.2")
Traceback (most recent call last):
...
companion.mavlink.connection.EndpointError: connection string 'udpout:10.0.0.2' needs HOST:PORT
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

__all__ = [
    "DEFAULT_BAUD",
    "SCHEMES",
    "Endpoint",
    "EndpointError",
    "parse_endpoint",
]

SCHEMES: Final = ("udpin", "udpout", "tcp", "tcpin", "serial")
"""The canonical schemes an :class:`Endpoint` carries."""

DEFAULT_BAUD: Final = 57600
"""Serial baud rate when none is given (MAVProxy's and MAVSDK's default)."""

_ALIASES: Final[dict[str, str]] = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "udpbcast": "udpout",
    "tcp": "tcp",
    "tcpout": "tcp",
    "tcpin": "tcpin",
    "serial": "serial",
}
_LISTENING: Final = frozenset({"udpin", "tcpin"})
_WINDOWS_PORT: Final = re.compile(r"^COM\d+$", re.IGNORECASE)


class EndpointError(ValueError):
    """A connection string could not be parsed (the message is one line naming the problem)."""


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection string.

    Attributes
    ----------
    scheme : str
        One of :data:`SCHEMES`: ``udpin`` (UDP listen), ``udpout`` (UDP send), ``tcp`` (TCP
        client), ``tcpin`` (TCP listen), ``serial``.
    host : str
        Network host ('' for serial).
    port : int
        UDP/TCP port (0 for serial; 0 on a listening scheme lets the OS choose).
    device : str
        Serial device path or name ('' for network schemes).
    baud : int
        Serial baud rate (0 for network schemes).
    """

    scheme: str
    host: str
    port: int
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial:{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"

    @property
    def is_datagram(self) -> bool:
        """True for UDP (message boundaries kept), False for byte streams (TCP, serial)."""
        return self.scheme in ("udpin", "udpout")

    @property
    def is_listening(self) -> bool:
        """True when we wait for the other side (``udpin``, ``tcpin``)."""
        return self.scheme in _LISTENING


def _parse_baud(text: str | None, whole: str) -> int:
    if text is None:
        return DEFAULT_BAUD
    try:
        baud = int(text)
    except ValueError:
        raise EndpointError(f"bad baud rate {text!r} in connection string {whole!r}") from None
    if baud <= 0:
        raise EndpointError(f"baud rate must be positive in connection string {whole!r}")
    return baud


def _serial(device: str, baud_text: str | None, whole: str) -> Endpoint:
    if not device:
        raise EndpointError(f"serial connection string {whole!r} needs a device path")
    return Endpoint("serial", "", 0, device, _parse_baud(baud_text, whole))


def _parse_port(text: str, whole: str, *, allow_zero: bool) -> int:
    try:
        port = int(text)
    except ValueError:
        raise EndpointError(f"bad port {text!r} in connection string {whole!r}") from None
    low = 0 if allow_zero else 1
    if not low <= port <= 65535:
        raise EndpointError(f"port {port} out of range {low}..65535 in connection string {whole!r}")
    return port


def parse_endpoint(text: str) -> Endpoint:
    """Parse one connection string (any form of the table in the module docstring).

    Parameters
    ----------
    text : str
        The connection string, e.g. ``udpin:0.0.0.0:14550`` or ``/dev/ttyUSB0,57600``.

    Returns
    -------
    Endpoint

    Raises
    ------
    EndpointError
        If the scheme is unknown or the host, port, device or baud rate is missing or invalid.
    """
    whole = text.strip()
    if not whole:
        raise EndpointError("empty connection string (e.g. udpin:0.0.0.0:14550)")
    # MAVProxy serial forms: /dev/X[,BAUD], COM3[,BAUD]
    head, comma, baud_text = whole.partition(",")
    if whole.startswith("/") or _WINDOWS_PORT.match(head):
        return _serial(head, baud_text if comma else None, whole)
    if ":" not in whole:
        raise EndpointError(f"connection string {whole!r} needs a scheme, e.g. udpin:0.0.0.0:14540")
    scheme_text, rest = whole.split(":", 1)
    scheme = _ALIASES.get(scheme_text.lower())
    if scheme is None:
        known = ", ".join(sorted(_ALIASES))
        raise EndpointError(f"unknown scheme {scheme_text!r} in {whole!r} (known: {known})")
    if rest.startswith("//"):
        rest = rest[2:]
    if scheme == "serial":
        device, sep, baud = rest.rpartition(":")
        if not sep or not baud.lstrip("-").isdigit():
            return _serial(rest, None, whole)
        return _serial(device, baud, whole)
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise EndpointError(f"connection string {whole!r} needs HOST:PORT")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    listening = scheme in _LISTENING
    if not host:
        if not listening:
            raise EndpointError(f"connection string {whole!r} needs a host")
        host = "0.0.0.0"
    port = _parse_port(port_text, whole, allow_zero=listening)
    return Endpoint(scheme, host, port)
