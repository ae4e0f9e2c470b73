"""One-line error handling shared by the console scripts (``companion``, ``sitl-mock``).

Examples
--------
>>> def boom() -> int:
...     raise ValueError("bad input")
>>> run_reporting_errors("demo", boom, (ValueError,))  # prints "demo: error: bad input"
2
"""

from __future__ import annotations

import errno
from collections.abc import Callable
from pathlib import Path

from companion.cli_common import after_broken_pipe, error_line

BIND_PROBLEMS = {
    errno.EADDRINUSE: "is already in use (another program has it; pick a free port)",
    errno.EADDRNOTAVAIL: "is not an address of this machine",
    errno.EACCES: "needs privileges to bind (a port below 1024?)",
}
"""What a failed bind means, by ``errno``, in words that follow ``KEY HOST:PORT``."""


def bind_problem(exc: OSError) -> str | None:
    """The words for a failed bind (``is already in use ...``), ``None`` if not a bind error."""
    return BIND_PROBLEMS.get(exc.errno or 0)


def dir_problem(flag: str, path: Path) -> str | None:
    """``FLAG: PATH exists and is not a directory`` if ``path`` (or a parent) is a file."""
    for p in (path, *path.parents):
        if p.exists():
            return None if p.is_dir() else f"{flag}: {p} exists and is not a directory"
    return None


def os_error_text(exc: OSError) -> str:
    """``FILE: problem`` for an ``OSError`` (its ``strerror``, with the file(s) it names).

    >>> os_error_text(FileExistsError(17, "File exists", "history"))
    'history: File exists'
    """
    text = exc.strerror or str(exc)
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(names)}: {text}" if names else text


def run_reporting_errors(
    prog: str, fn: Callable[[], int], user_errors: tuple[type[Exception], ...]
) -> int:
    """Run ``fn`` and return its exit code, turning expected errors into one line on stderr.

    Parameters
    ----------
    prog : str
        The command's name, the prefix of the message (``prog: error: ...``).
    fn : callable
        The command; returns the exit code.
    user_errors : tuple of exception classes
        Errors in the user's input, reported with their message (exit code 2).

    Returns
    -------
    int
        ``fn()``'s exit code; 2 after a user error or an ``OSError`` (:func:`os_error_text`);
        130 after Ctrl-C; 141, quietly, when the reader of stdout went away (``| head``).
    """
    try:
        return fn()
    except BrokenPipeError:
        return after_broken_pipe()
    except user_errors as exc:
        error_line(prog, exc)
        return 2
    except OSError as exc:
        error_line(prog, os_error_text(exc))
        return 2
    except KeyboardInterrupt:
        return 130
