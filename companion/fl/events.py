"""What the federated round machine reports (frozen values) and its usage errors."""

from __future__ import annotations

from dataclasses import dataclass

from companion.fl.messages import Weights


class RoundError(RuntimeError):
    """Base class of the round machine's usage errors."""


class NotLeaderError(RoundError):
    """Only the leader can start a round."""


class RoundInProgressError(RoundError):
    """A round is already running."""


class NoTrainingRequestError(RoundError):
    """``submit_update`` without a pending :class:`TrainRequested`."""


@dataclass(frozen=True, slots=True)
class RoundResult:
    """What the leader aggregated."""

    round_no: int
    weights: Weights
    participants: tuple[int, ...]
    stragglers: tuple[int, ...]
    n_samples: int
    started_s: float
    finished_s: float
    resends: int

    @property
    def duration_s(self) -> float:
        """Round time from start to aggregation."""
        return self.finished_s - self.started_s


@dataclass(frozen=True, slots=True)
class TrainRequested:
    """Train on ``weights`` (the global model) and call ``submit_update``."""

    round_no: int
    weights: Weights
    leader_id: int
    at_s: float


@dataclass(frozen=True, slots=True)
class GlobalModelUpdated:
    """A new global model (aggregate of ``round_no``) arrived or was made here."""

    round_no: int
    weights: Weights
    at_s: float


@dataclass(frozen=True, slots=True)
class RoundCompleted:
    """Leader: the round was aggregated."""

    result: RoundResult


@dataclass(frozen=True, slots=True)
class RoundFailed:
    """Leader: no quorum by the deadline, or the leader stepped down; the model is kept."""

    round_no: int
    reason: str
    arrived: tuple[int, ...]
    stragglers: tuple[int, ...]
    at_s: float


@dataclass(frozen=True, slots=True)
class LeaderChanged:
    """This node now follows ``new_leader`` (``is_self`` when it leads)."""

    old_leader: int | None
    new_leader: int
    is_self: bool
    reason: str
    at_s: float


@dataclass(frozen=True, slots=True)
class AppMessage:
    """An application payload broadcast by a peer (e.g. the plan)."""

    sender: int
    tag: int
    payload: bytes
    at_s: float


RoundEvent = (
    TrainRequested | GlobalModelUpdated | RoundCompleted | RoundFailed | LeaderChanged | AppMessage
)
