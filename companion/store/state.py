"""A companion's small durable state beside its flight history: one JSON file, written atomically.

``history_dir/drone<ID>.state.json`` holds what the companion's report needs and a restart
would otherwise lose (:mod:`companion.app.persist` says what): the federated rounds, leg
times, the prediction log, readiness and vehicle changes, lost drones, counters. The flight
history (:mod:`companion.store.history`, SQLite) keeps the telemetry; this file keeps the
companion's own record of the mission.

Durability: a write goes to a temporary file in the same folder, is flushed and ``fsync``-ed,
then renamed over the old file (``os.replace``, atomic on POSIX) and the folder is
``fsync``-ed; a process killed at any point leaves the old file or the new one, never a
mixture. The file names its drone, swarm and flight: a state of another flight (a new request)
is ignored, one of another drone or swarm, or a file that is not such a state, is an error
(:class:`StateFileError`, one line naming the file).

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> f = StateFile(d / "drone1.state.json", drone_id=1, swarm_id=7, flight_id="req1-d1")
>>> f.load() is None
True
>>> f.save({"rounds": [1, 2]})
>>> f.load()["rounds"]
[1, 2]
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["STATE_VERSION", "StateFile", "StateFileError", "state_path"]

STATE_VERSION = 1


class StateFileError(ValueError):
    """A state file that cannot be used; the message is one line naming the file."""


def state_path(history_dir: Path, drone_id: int) -> Path:
    """Where drone ``drone_id``'s state file lives (beside ``drone<ID>.sqlite``)."""
    return history_dir / f"drone{drone_id}.state.json"


def _finite(obj: Any) -> Any:
    """``obj`` with every non-finite float as ``None`` (JSON has no NaN or infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


class StateFile:
    """The JSON state of one drone's current flight (see the module notes).

    Parameters
    ----------
    path : Path
        The file (its folder is created at the first save).
    drone_id, swarm_id : int
        Whose state it is (a file of another drone or swarm is refused).
    flight_id : str
        The current flight; a file of another flight is ignored (and replaced at the first
        save).
    """

    def __init__(self, path: Path, *, drone_id: int, swarm_id: int, flight_id: str) -> None:
        self.path = Path(path)
        self.drone_id = drone_id
        self.swarm_id = swarm_id
        self.flight_id = flight_id
        self.saves = 0

    def load(self) -> dict[str, Any] | None:
        """The stored state of the current flight (``None``: no file, or another flight's)."""
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise StateFileError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        try:
            doc = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise StateFileError(f"{self.path}: not a companion state file ({exc})") from None
        if not isinstance(doc, dict) or doc.get("version") != STATE_VERSION:
            raise StateFileError(
                f"{self.path}: not a companion state file (version "
                f"{doc.get('version') if isinstance(doc, dict) else None!r}, expected "
                f"{STATE_VERSION})"
            )
        if doc.get("drone_id") != self.drone_id:
            raise StateFileError(
                f"{self.path} belongs to drone {doc.get('drone_id')}, not {self.drone_id}"
            )
        if doc.get("swarm_id") != self.swarm_id:
            raise StateFileError(
                f"{self.path} belongs to swarm {doc.get('swarm_id')}, not {self.swarm_id}"
            )
        if doc.get("flight_id") != self.flight_id:
            return None
        state = doc.get("state")
        if not isinstance(state, dict):
            raise StateFileError(f"{self.path}: 'state' must be an object")
        return state

    def save(self, state: dict[str, Any]) -> None:
        """Replace the stored state with ``state`` (atomically, see the module notes)."""
        doc = {
            "version": STATE_VERSION,
            "drone_id": self.drone_id,
            "swarm_id": self.swarm_id,
            "flight_id": self.flight_id,
            "state": state,
        }
        data = json.dumps(_finite(doc), separators=(",", ":"), allow_nan=False).encode()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.path)
        with contextlib.suppress(OSError):  # the rename itself durable (not on every system)
            dfd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
        self.saves += 1
