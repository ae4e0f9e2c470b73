"""ARM retried with back-off while the autopilot refuses it (pure, wall time passed in).

Real autopilots refuse MAV_CMD_COMPONENT_ARM_DISARM for their first seconds (ArduCopter: DENIED
/ FAILED with STATUSTEXT "PreArm: Need 3D Fix", "PreArm: EKF attitude is bad" until GPS and EKF
are ready; ArduPilot Copter docs, *Pre-Arm Safety Checks*). Hammering the autopilot does not make
it ready sooner: after a refusal the next ARM waits 1, 2, 4, 8, 8, ... s of wall time.
The last refusal (result and when) stays available to whoever surfaces the reason.

Examples
--------
>>> b = ArmBackoff()
>>> b.refused(2, at_s=10.0)
ArmRefusal(result=2, at_s=10.0, attempt=1, retry_in_s=1.0)
>>> b.may_send(10.5), b.may_send(11.0)
(False, True)
>>> b.refused(2, at_s=11.1).retry_in_s
2.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from companion.link.commands import (
    RESULT_DENIED,
    RESULT_FAILED,
    RESULT_TEMPORARILY_REJECTED,
    result_name,
)

__all__ = ["ARM_BACKOFF_S", "REFUSALS", "ArmBackoff", "ArmRefusal"]

ARM_BACKOFF_S: Final = (1.0, 2.0, 4.0, 8.0)
"""Waits before the 1st, 2nd, 3rd, 4th and later re-sends after a refusal (capped at 8 s)."""
REFUSALS: Final = frozenset({RESULT_DENIED, RESULT_FAILED, RESULT_TEMPORARILY_REJECTED})
"""MAV_RESULTs that mean "not now" for ARM (retried with back-off)."""


@dataclass(frozen=True, slots=True)
class ArmRefusal:
    """One refused ARM.

    Attributes
    ----------
    result : int
        MAV_RESULT of the refusal.
    at_s : float
        When it came (the caller's wall / monotonic seconds).
    attempt : int
        How many refusals in a row, this one included.
    retry_in_s : float
        The wait before the next ARM.
    """

    result: int
    at_s: float
    attempt: int
    retry_in_s: float

    @property
    def result_name(self) -> str:
        """``DENIED``, ``FAILED``, ``TEMPORARILY_REJECTED``."""
        return result_name(self.result)


class ArmBackoff:
    """When the next ARM may go, after refusals."""

    def __init__(self, delays_s: tuple[float, ...] = ARM_BACKOFF_S) -> None:
        if not delays_s or any(d <= 0 for d in delays_s):
            raise ValueError("back-off delays must be positive")
        self.delays_s = delays_s
        self.refusals = 0
        """Refusals since the pilot was created (all legs)."""
        self.streak = 0
        """Refusals in a row (reset when the vehicle arms)."""
        self.last: ArmRefusal | None = None
        self._not_before_s: float | None = None

    def refused(self, result: int, at_s: float) -> ArmRefusal:
        """Record a refusal at ``at_s``; the next ARM waits."""
        delay = self.delays_s[min(self.streak, len(self.delays_s) - 1)]
        self.streak += 1
        self.refusals += 1
        self.last = ArmRefusal(result, at_s, self.streak, delay)
        self._not_before_s = at_s + delay
        return self.last

    def may_send(self, now_s: float) -> bool:
        """The back-off (if any) is over at ``now_s``."""
        return self._not_before_s is None or now_s >= self._not_before_s

    def waiting(self, now_s: float) -> bool:
        """Inside a back-off wait."""
        return not self.may_send(now_s)

    def armed(self) -> None:
        """The vehicle armed: the next refusal starts from 1 s again."""
        self.streak = 0
        self._not_before_s = None
