"""Signing diagnostics of the vehicle link: one line per mistake instead of silent timeouts.

MAVLink 2 signing (https://mavlink.io/en/guide/message_signing.html) fails quietly by design: a
frame with a bad signature, or an unsigned frame where signing is required, is just dropped.
An autopilot with a key signs everything it sends and drops unsigned or wrongly signed frames;
one without a key sends unsigned frames and accepts all (PX4 "MAVLink Message Signing":
"No key ... all messages are sent unsigned and all incoming messages are accepted"; "Valid key
... Outgoing messages are signed. Incoming messages must be signed"). So each mistake shows
as a pattern the endpoint can see:

* **wrong key** (both sign, keys differ): the vehicle's frames fail our signature check and the
  link never comes up. After :data:`MIN_FRAMES` such frames while the link is down (a vehicle
  sending only its 1 Hz HEARTBEAT: about 2 s; always within 5 s): "vehicle frames fail the
  signature check (wrong key? N frames rejected from ADDR)";
* **no key here** (the vehicle signs, ``swarm.sign_key`` unset): we accept its frames (the link
  comes up) but it drops our unsigned commands. At the first signed frame of the vehicle:
  "the vehicle signs its frames but no sign key is configured (swarm.sign_key)";
* **no key there** (we sign, the vehicle does not): its unsigned frames are rejected (the link
  never comes up) — after :data:`MIN_FRAMES` of them: a line suggesting the vehicle lacks the
  key; with ``allow_unsigned`` the link comes up, and :data:`MIN_TIMEOUTS` commands timing out
  with no answer at all give the same advice.

Each line is given once per link outage (re-armed when the link comes up) and never while the
link is up (a flood of wrongly signed datagrams from elsewhere is counted, not reported, while
the vehicle's own frames pass). Pure: the endpoint calls it with the time passed in.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable
from typing import Final

from companion.link.notices import SigningIssue, SigningProblem, format_source

__all__ = ["MIN_FRAMES", "MIN_TIMEOUTS", "SigningWatch"]

MIN_FRAMES: Final = 3
"""Rejected frames of the vehicle before a wrong-key / unsigned-vehicle line."""
MIN_TIMEOUTS: Final = 3
"""Commands timing out (none answered) before the "vehicle lacks the key" line."""
_MAX_SOURCES: Final = 64


class SigningWatch:
    """Turns the endpoint's signature rejections into :class:`SigningProblem` lines.

    Parameters
    ----------
    have_key : bool
        A signing key is configured here (``swarm.sign_key``).
    """

    def __init__(self, have_key: bool) -> None:
        self.have_key = have_key
        self._bad: Counter[Hashable | None] = Counter()
        self._unsigned: Counter[Hashable | None] = Counter()
        self._told: set[SigningIssue] = set()
        self._timeouts = 0
        self._answered = False
        self.vehicle_unsigned = False
        """The vehicle's latest accepted frame was unsigned."""

    def _once(self, issue: SigningIssue, line: str, now_s: float) -> list[SigningProblem]:
        if issue in self._told:
            return []
        self._told.add(issue)
        return [SigningProblem(issue, line, now_s)]

    @staticmethod
    def _count(counter: Counter[Hashable | None], source: Hashable | None) -> None:
        if source in counter or len(counter) < _MAX_SOURCES:
            counter[source] += 1

    def on_bad_signature(
        self, source: Hashable | None, link_up: bool, now_s: float
    ) -> list[SigningProblem]:
        """A frame of the vehicle's system failed the signature check."""
        self._count(self._bad, source)
        total = sum(self._bad.values())
        if link_up or total < MIN_FRAMES:
            return []
        where, n = self._bad.most_common(1)[0]
        line = (
            f"vehicle frames fail the signature check (wrong key? {n} frames rejected from "
            f"{format_source(where)})"
        )
        return self._once(SigningIssue.WRONG_KEY, line, now_s)

    def on_unsigned_rejected(
        self, source: Hashable | None, link_up: bool, now_s: float
    ) -> list[SigningProblem]:
        """An unsigned frame of the vehicle's system was rejected (we require signatures)."""
        self._count(self._unsigned, source)
        total = sum(self._unsigned.values())
        if link_up or total < MIN_FRAMES:
            return []
        where, n = self._unsigned.most_common(1)[0]
        line = (
            f"the vehicle does not sign its frames ({n} unsigned frames rejected from "
            f"{format_source(where)}): it lacks the key swarm.sign_key holds? (set the same "
            "key on the vehicle, or remove swarm.sign_key)"
        )
        return self._once(SigningIssue.VEHICLE_UNSIGNED, line, now_s)

    def on_vehicle_frame(self, signed: bool, now_s: float) -> list[SigningProblem]:
        """A frame of the vehicle was accepted (``signed``: it carried a signature)."""
        self.vehicle_unsigned = not signed
        if signed and not self.have_key:
            line = "the vehicle signs its frames but no sign key is configured (swarm.sign_key)"
            return self._once(SigningIssue.NO_KEY, line, now_s)
        return []

    def on_command_answered(self) -> None:
        """A COMMAND_ACK of the vehicle arrived: it hears our signed frames."""
        self._answered = True
        self._timeouts = 0

    def on_command_timeout(self, now_s: float) -> list[SigningProblem]:
        """A command got no answer at all after its retries."""
        self._timeouts += 1
        if not self.have_key or self._answered or not self.vehicle_unsigned:
            return []
        if self._timeouts < MIN_TIMEOUTS:
            return []
        line = (
            f"{self._timeouts} commands timed out and the vehicle's frames are unsigned: the "
            "vehicle may lack the key swarm.sign_key holds (or does not support signing)"
        )
        return self._once(SigningIssue.COMMANDS_UNANSWERED, line, now_s)

    def on_link_up(self) -> None:
        """The vehicle's link came up: counts start over and the lines may be given again."""
        self._bad.clear()
        self._unsigned.clear()
        self._told.discard(SigningIssue.WRONG_KEY)
        self._told.discard(SigningIssue.VEHICLE_UNSIGNED)
