"""Connection strings for the vehicle link: ``udpin:``, ``udpout:``, ``tcp:``, ``serial:``.

API
---
``parse_endpoint(text) -> Endpoint`` parses one connection string (MAVProxy / MAVSDK style):

============================  =====================================================
``udpin:HOST:PORT``           listen on HOST:PORT; reply to whoever spoke last
``udpout:HOST:PORT``          send to HOST:PORT (local port chosen by the OS)
``udp:HOST:PORT``             alias of ``udpin`` (MAVProxy convention)
``tcp:HOST:PORT``             connect to a TCP server (a stream)
``serial:/dev/ttyX[:BAUD]``   serial device, default 57600 baud (optional edge)
============================  =====================================================

``udp://HOST:PORT`` (MAVSDK's listen form) and ``udpin://`` etc. are accepted too.
Invalid strings raise :class:`EndpointError` with a one-line message naming the problem.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["Endpoint", "EndpointError", "Transport", "parse_endpoint"]


class EndpointError(ValueError):
    """A connection string could not be parsed."""


class Transport(enum.Enum):
    """How the endpoint moves bytes."""

    UDP_IN = "udpin"
    UDP_OUT = "udpout"
    TCP = "tcp"
    SERIAL = "serial"


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection string.

    Attributes
    ----------
    transport : Transport
        UDP listen, UDP send, TCP client or serial.
    host : str
        Host (or, for serial, the device path).
    port : int
        UDP/TCP port; 0 for serial (and allowed for ``udpin`` to let the OS choose).
    baud : int
        Serial baud rate (0 for network transports).
    """

    transport: Transport
    host: str
    port: int
    baud: int = 0

    def __str__(self) -> str:
        if self.transport is Transport.SERIAL:
            return f"serial:{self.host}:{self.baud}"
        return f"{self.transport.value}:{self.host}:{self.port}"

    @property
    def is_datagram(self) -> bool:
        """True for UDP (message boundaries kept), False for byte streams."""
        return self.transport in (Transport.UDP_IN, Transport.UDP_OUT)


_ALIASES = {
    "udpin": Transport.UDP_IN,
    "udp": Transport.UDP_IN,
    "udpout": Transport.UDP_OUT,
    "udpbcast": Transport.UDP_OUT,
    "tcp": Transport.TCP,
    "serial": Transport.SERIAL,
}


def _parse_port(text: str, whole: str, *, allow_zero: bool) -> int:
    try:
        port = int(text)
    except ValueError:
        raise EndpointError(f"bad port {text!r} in connection string {whole!r}") from None
    low = 0 if allow_zero else 1
    if not low <= port <= 65535:
        raise EndpointError(f"port {port} out of range {low}..65535 in {whole!r}")
    return port


def parse_endpoint(text: str) -> Endpoint:
    """Parse a connection string such as ``udpin:0.0.0.0:14540``.

    Parameters
    ----------
    text : str
        The connection string.

    Returns
    -------
    Endpoint

    Raises
    ------
    EndpointError
        If the scheme is unknown or the host/port is missing or invalid.
    """
    whole = text.strip()
    if ":" not in whole:
        raise EndpointError(f"connection string {whole!r} needs a scheme, e.g. udpin:0.0.0.0:14540")
    scheme, rest = whole.split(":", 1)
    scheme = scheme.lower()
    if rest.startswith("//"):
        rest = rest[2:]
    transport = _ALIASES.get(scheme)
    if transport is None:
        known = ", ".join(sorted(_ALIASES))
        raise EndpointError(f"unknown scheme {scheme!r} in {whole!r} (known: {known})")
    if transport is Transport.SERIAL:
        device, _, baud_text = rest.partition(":")
        if not device:
            raise EndpointError(f"serial connection string {whole!r} needs a device path")
        baud = 57600
        if baud_text:
            try:
                baud = int(baud_text)
            except ValueError:
                raise EndpointError(f"bad baud rate {baud_text!r} in {whole!r}") from None
            if baud <= 0:
                raise EndpointError(f"baud rate must be positive in {whole!r}")
        return Endpoint(Transport.SERIAL, device, 0, baud)
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise EndpointError(f"connection string {whole!r} needs HOST:PORT")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not host:
        if transport is Transport.UDP_IN:
            host = "0.0.0.0"
        else:
            raise EndpointError(f"connection string {whole!r} needs a host")
    port = _parse_port(port_text, whole, allow_zero=transport is Transport.UDP_IN)
    return Endpoint(transport, host, port)
