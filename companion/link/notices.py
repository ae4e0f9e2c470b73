"""Link notices: what the vehicle link tells the operator about trust (frozen events).

The sans-IO endpoint (:mod:`companion.link.codec`) returns these with its other
:data:`~companion.link.codec.LinkEvent` values; the companion core logs each ``line`` and, for
the first of a kind, sends it as STATUSTEXT with a ground-station event
(:mod:`companion.app.core_vehicle`). Nothing here prints.
"""

from __future__ import annotations

import enum
from collections.abc import Hashable
from dataclasses import dataclass

__all__ = ["LinkNotice", "SigningIssue", "SigningProblem", "VehicleSpoofed", "format_source"]


def format_source(source: Hashable | None) -> str:
    """``"127.0.0.1:14540"`` for a UDP address, ``"the link"`` for a byte stream's one peer."""
    if source is None:
        return "the link"
    if isinstance(source, tuple) and len(source) == 2:
        return f"{source[0]}:{source[1]}"
    return str(source)


@dataclass(frozen=True, slots=True)
class VehicleSpoofed:
    """Frames claiming the locked vehicle's system id from another source (dropped).

    Attributes
    ----------
    source : str
        The other source (:func:`format_source`), or ``"N addresses"`` in a summary.
    sysid : int
        The system id they claim.
    frames : int
        Frames dropped: 1 for the first one from a new source, else since the last summary.
    total : int
        Every such frame since the endpoint started.
    first : bool
        The first frame from this source (a summary otherwise).
    locked_to : str
        Where the vehicle is locked (:func:`format_source`).
    at_s : float
        Monotonic time.
    """

    source: str
    sysid: int
    frames: int
    total: int
    first: bool
    locked_to: str
    at_s: float

    @property
    def line(self) -> str:
        """One log line."""
        if self.first:
            return (
                f"frames claiming vehicle system {self.sysid} from {self.source} are dropped: "
                f"the vehicle is locked to {self.locked_to} (spoofed, or another swarm's vehicle)"
            )
        return (
            f"{self.frames} more frames claiming vehicle system {self.sysid} dropped from "
            f"{self.source} ({self.total} in all; the vehicle is locked to {self.locked_to})"
        )


class SigningIssue(enum.Enum):
    """What is wrong with MAVLink 2 signing on the vehicle link."""

    WRONG_KEY = "wrong key"
    """The vehicle signs with another key: its frames fail our signature check."""
    NO_KEY = "no key"
    """The vehicle signs but we have no key (our unsigned commands will be refused)."""
    VEHICLE_UNSIGNED = "vehicle unsigned"
    """We sign, the vehicle's frames are unsigned: it has no key (or signing is off)."""
    COMMANDS_UNANSWERED = "commands unanswered"
    """We sign, its frames are unsigned (accepted) and every command times out."""


@dataclass(frozen=True, slots=True)
class SigningProblem:
    """A signing mistake, in one line naming the setting (``swarm.sign_key``)."""

    issue: SigningIssue
    line: str
    at_s: float


LinkNotice = VehicleSpoofed | SigningProblem
