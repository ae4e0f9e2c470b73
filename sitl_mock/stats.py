"""The mock vehicle's counters of what came in and went out.

Examples
--------
>>> s = Stats()
>>> s.bad_frames += 1
>>> s.as_dict()["bad_frames"]
1
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Stats:
    """Counters of what came in and went out; bad input is counted here and dropped."""

    datagrams_in: int = 0
    messages_in: int = 0
    bad_frames: int = 0
    """Bad CRC, bad length, bad prefix (random bytes)."""
    truncated: int = 0
    bad_signature: int = 0
    other_target: int = 0
    """Messages addressed to another system or component."""
    unknown_msgid: int = 0
    malformed: int = 0
    """Commands or messages with impossible fields."""
    unsupported_command: int = 0
    handler_errors: int = 0
    link_dropped_in: int = 0
    link_dropped_out: int = 0
    messages_out: int = 0
    bytes_out: int = 0
    physics_steps: int = 0

    def as_dict(self) -> dict[str, int]:
        """All counters."""
        return dict(self.__dict__)
