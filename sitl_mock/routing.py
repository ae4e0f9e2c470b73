"""Which link each of the vehicle's frames goes to: everyone (telemetry) or one requester.

A real autopilot answers a command on the channel it came in on: ArduPilot's
``GCS_MAVLINK::handle_command_long_packet`` returns its result to the receiving
``GCS_MAVLINK`` instance, which sends the COMMAND_ACK on its own channel, and requested
messages, PARAM_VALUE replies to PARAM_REQUEST_READ / _LIST and the mission protocol go the
same way; telemetry streams, STATUSTEXT and the PARAM_VALUE announcing a changed value go to
every channel (``GCS::send_parameter_value``, ``GCS::send_text``).

An edge (UDP socket, serial port, a test) passes an opaque, hashable *link* with each datagram
to :meth:`sitl_mock.vehicle.Vehicle.receive` (for UDP, the sender's address; for a byte stream,
any constant naming the port) and sends each :class:`Outgoing` frame where
:meth:`Outgoing.is_for` says.

Examples
--------
>>> o = Outgoing(b"\\xfd", to=("127.0.0.1", 14550))
>>> o.is_for(("127.0.0.1", 14550)), o.is_for("serial0"), o.broadcast
(True, False, False)
>>> Outgoing(b"\\xfd").is_for("serial0")
True
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Final

Link = Hashable
"""An edge's name for the link a datagram came in on (compared with ``==``)."""


class _Reply:
    def __repr__(self) -> str:
        return "REPLY"


REPLY: Final = _Reply()
"""``to`` of a frame answering the datagram being handled: the link it came in on."""


@dataclass(frozen=True)
class Outgoing:
    """One MAVLink frame and the link it is for (``None``: every link)."""

    data: bytes
    to: Link | None = None

    @property
    def broadcast(self) -> bool:
        """Telemetry (or a notice) for every link."""
        return self.to is None

    def is_for(self, link: Link) -> bool:
        """Whether an edge should send this frame on ``link``."""
        return self.to is None or self.to == link
