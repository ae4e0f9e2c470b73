"""One-line errors for a companion that cannot open what its configuration names.

A port that is taken, an address that is not this machine's, a history directory that is a
file: each becomes a :class:`companion.config.ConfigError` naming the configuration key, the
value and the problem (``drone[2].peer 127.0.0.1:15541 is already in use``), which the command
line prints as one line with exit code 2.
"""

from __future__ import annotations

from companion.cli_errors import bind_problem, os_error_text
from companion.config import ConfigError, SwarmConfig

__all__ = ["bind_error", "drone_key", "path_error"]


def drone_key(cfg: SwarmConfig, drone_id: int, key: str) -> str:
    """The configuration key of ``drone_id``'s ``key``, as the config errors name it
    (``drone[N].key``, N the 1-based position in the file)."""
    for i, d in enumerate(cfg.drones):
        if d.drone_id == drone_id:
            return f"drone[{i + 1}].{key}"
    return f"drone {drone_id} {key}"


def bind_error(key: str, where: str, exc: OSError) -> ConfigError:
    """``KEY WHERE is already in use`` (or the OS's words for another failure)."""
    problem = bind_problem(exc)
    if problem is None:
        problem = f"cannot be opened: {os_error_text(exc)}"
    return ConfigError(f"{key} {where} {problem}")


def path_error(key: str, exc: OSError) -> ConfigError:
    """``KEY: FILE: problem`` for a file or directory the configuration names."""
    if isinstance(exc, FileExistsError | NotADirectoryError) and exc.filename is not None:
        return ConfigError(f"{key}: {exc.filename} exists and is not a directory")
    return ConfigError(f"{key}: {os_error_text(exc)}")
