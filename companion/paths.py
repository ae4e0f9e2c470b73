"""Where the real data lives: ``../shared/data`` beside the repository, or an explicit override.

The override is passed in by the caller (a ``--data`` flag); the environment variable
``FAILSENTIENT_DATA`` is read only by command-line edges through :func:`data_dir`.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
"""The checkout (or site-packages parent) this package was imported from."""

IN_CHECKOUT = (REPO_ROOT / "pyproject.toml").is_file()
"""True when running from a source checkout (also an editable install), False from a wheel."""

DEFAULT_DATA_DIR = REPO_ROOT.parent / "shared" / "data" if IN_CHECKOUT else Path("../shared/data")
"""``../shared/data`` beside the checkout; installed from a wheel: from the current folder."""


class DataNotFoundError(FileNotFoundError):
    """The shared data folder (or a file in it) is missing."""


def data_dir(override: str | os.PathLike[str] | None = None) -> Path:
    """The data folder: ``override``, else ``$FAILSENTIENT_DATA``, else ``../shared/data``."""
    if override is not None:
        return Path(override)
    env = os.environ.get("FAILSENTIENT_DATA")
    return Path(env) if env else DEFAULT_DATA_DIR


def runs_dir() -> Path:
    """Where commands write their run folders: ``runs/`` of the checkout, else ``./runs``
    (never inside site-packages)."""
    return REPO_ROOT / "runs" if IN_CHECKOUT else Path.cwd() / "runs"


def require(path: Path, what: str) -> Path:
    """Return ``path`` if it exists, else raise :class:`DataNotFoundError` naming ``what``."""
    if not path.exists():
        raise DataNotFoundError(f"{what} not found at {path} (pass --data DIR to point elsewhere)")
    return path
