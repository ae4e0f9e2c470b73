"""The federated replay state (:mod:`companion.fl.replay`) kept in the drone's history database.

The state is one JSON row of the history's ``meta`` table (key ``fl_replay``), so it lives in
the history directory beside the flight data and is committed (WAL) before :meth:`save`
returns, as the replay design needs ("written before use").
"""

from __future__ import annotations

import json

from companion.fl.replay import ReplayState
from companion.store.history import FlightHistory, HistoryFileError

__all__ = ["META_KEY", "HistoryReplayStore"]

META_KEY = "fl_replay"


class HistoryReplayStore:
    """A :class:`companion.fl.replay.ReplayStore` backed by a :class:`FlightHistory`.

    Parameters
    ----------
    history : FlightHistory
        The open history of this drone.
    """

    def __init__(self, history: FlightHistory) -> None:
        self.history = history

    def load(self) -> ReplayState | None:
        """The saved state, ``None`` if there is none.

        Raises
        ------
        HistoryFileError
            The stored row is not a valid replay state (one line naming the file).
        """
        raw = self.history.meta(META_KEY)
        if raw is None:
            return None
        try:
            data = json.loads(raw)
            peers = {int(k): int(v) for k, v in dict(data["peers"]).items()}
            return ReplayState(int(data["epoch"]), peers)
        except (ValueError, TypeError, KeyError) as exc:
            raise HistoryFileError(
                f"{self.history.path}: meta {META_KEY!r} is not a replay state ({exc})"
            ) from None

    def save(self, state: ReplayState) -> None:
        """Commit ``state`` to the history database."""
        body = {"epoch": state.epoch, "peers": {str(k): v for k, v in state.peers.items()}}
        self.history.set_meta(META_KEY, json.dumps(body, sort_keys=True))
