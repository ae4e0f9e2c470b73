"""What one companion counts and records for its report."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Counters", "RoundRecord"]


@dataclass
class RoundRecord:
    """One federated round as the leader saw it."""

    round_no: int
    node: int
    ok: bool
    participants: tuple[int, ...]
    stragglers: tuple[int, ...]
    duration_s: float
    reason: str = ""


@dataclass
class Counters:
    """What one companion counted (in its report)."""

    telemetry: int = 0
    features: int = 0
    energy_samples: int = 0
    commands_sent: int = 0
    commands_failed: int = 0
    link_lost: int = 0
    link_recovered: int = 0
    bad_peer_messages: int = 0
    leader_changes: int = 0
    feature_latency_s: list[float] = field(default_factory=list)
