"""The conventions every command line of the project shares.

One place for what a user sees the same way everywhere (``companion``, ``groundlink``,
``sitl-mock``, ``failsentient`` and ``python -m tools.X``):

* ``--version`` prints ``PROG VERSION`` (the installed distribution's version, from
  :mod:`importlib.metadata`) and exits 0.
* ``-v`` / ``-q``: the default shows our INFO lines (progress, decisions, "wrote FILE"); ``-v``
  adds our DEBUG lines, ``-vv`` also third-party libraries' DEBUG lines; ``-q`` shows warnings
  and errors only and turns progress bars off (:func:`progress_enabled`). The flags are
  accepted before and after a sub-command (``companion -v run ...`` = ``companion run -v ...``).
* Log lines go to stderr, one format for all commands, timestamps in **UTC** with milliseconds::

      2026-12-15 03:04:05.123Z INFO companion.d3: drone 3: vehicle link up

* A command's primary output (tables, reports, JSON) goes to stdout through :func:`output`; a
  user error is one line ``PROG: error: MESSAGE`` on stderr (:func:`error_line`), no timestamp,
  like argparse's own.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(prog="demo")
>>> add_common_options(p)
>>> verbosity(p.parse_args(["-vv"])), verbosity(p.parse_args(["-q"])), verbosity(p.parse_args([]))
(2, -1, 0)
>>> log_message("2026-12-15 03:04:05.123Z INFO companion.d3: drone 3: vehicle link up")
'drone 3: vehicle link up'
>>> log_message("not a log line")
'not a log line'
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
import time
from importlib import metadata

__all__ = [
    "BROKEN_PIPE_EXIT",
    "DATE_FORMAT",
    "DISTRIBUTION",
    "LOG_FORMAT",
    "OUR_LOGGERS",
    "add_common_options",
    "after_broken_pipe",
    "error_line",
    "log_message",
    "output",
    "package_version",
    "progress_enabled",
    "reset_logging",
    "setup_logging",
    "verbosity",
]

DISTRIBUTION = "failsentient-swarm"
"""The distribution whose version ``--version`` prints."""

LOG_FORMAT = "%(asctime)s.%(msecs)03dZ %(levelname)s %(name)s: %(message)s"
DATE_FORMAT = "%Y-%m-%d %H:%M:%S"
OUR_LOGGERS = ("companion", "groundlink", "sitl_mock", "tools")
"""Top-level loggers of our packages (the default level applies to these; others: WARNING)."""

_LINE = re.compile(
    r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3}Z (?:DEBUG|INFO|WARNING|ERROR|CRITICAL) [^ :]+: "
)
_state = {"verbosity": 0}
_handler: list[logging.Handler] = []


def package_version() -> str:
    """The installed version of ``failsentient-swarm`` (``0+unknown`` when not installed)."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "0+unknown"


def add_common_options(
    parser: argparse.ArgumentParser, *, prog: str | None = None, nested: bool = False
) -> None:
    """Add ``--version``, ``-v/--verbose`` and ``-q/--quiet`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser, or one of its sub-command parsers.
    prog : str, optional
        The name ``--version`` prints (default: the parser's ``prog``).
    nested : bool
        True for a sub-command's parser: its flags then default to "not given", so
        ``companion -v run`` keeps the ``-v`` given before the sub-command.

    Call it once the sub-commands are added: their parsers (and theirs) get the options too,
    nested.
    """
    _add_options(parser, prog, nested)
    done = {id(parser)}
    stack = [parser]
    while stack:
        for action in stack.pop()._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    if isinstance(sub, argparse.ArgumentParser) and id(sub) not in done:
                        done.add(id(sub))
                        _add_options(sub, None, True)
                        stack.append(sub)


def _add_options(parser: argparse.ArgumentParser, prog: str | None, nested: bool) -> None:
    name = prog or parser.prog
    parser.add_argument(
        "--version",
        action="version",
        version=f"{name} {package_version()}",
        help="print the version and exit",
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS if nested else 0,
        help="more detail: -v debug lines, -vv also the libraries' debug lines",
    )
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS if nested else False,
        help="warnings and errors only, no progress bars",
    )


def verbosity(args: argparse.Namespace) -> int:
    """-1 with ``-q``, else the number of ``-v`` (0 by default, at most 2)."""
    if getattr(args, "quiet", False):
        return -1
    return min(int(getattr(args, "verbose", 0) or 0), 2)


class _UtcFormatter(logging.Formatter):
    def formatTime(self, record: logging.LogRecord, datefmt: str | None = None) -> str:
        return time.strftime(datefmt or DATE_FORMAT, time.gmtime(record.created))


class _StderrHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to whatever ``sys.stderr`` is at the time (tests swap it)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def setup_logging(args: argparse.Namespace | int) -> int:
    """Configure logging for a command from its parsed arguments (or a verbosity number).

    Installs one stderr handler with :data:`LOG_FORMAT` (replacing the one a previous call
    installed, so ``main()`` can run many times in one process) and sets the levels: our
    loggers INFO (DEBUG with ``-v``, WARNING with ``-q``), the others WARNING (DEBUG with
    ``-vv``).

    Returns
    -------
    int
        The verbosity (see :func:`verbosity`).
    """
    v = args if isinstance(args, int) else verbosity(args)
    _state["verbosity"] = v
    root = logging.getLogger()
    for h in _handler:
        root.removeHandler(h)
    _handler.clear()
    handler = _StderrHandler(sys.stderr)
    handler.setFormatter(_UtcFormatter(LOG_FORMAT, DATE_FORMAT))
    root.addHandler(handler)
    _handler.append(handler)
    root.setLevel(logging.DEBUG if v >= 2 else logging.WARNING)
    ours = {-1: logging.WARNING, 0: logging.INFO}.get(v, logging.DEBUG)
    for name in OUR_LOGGERS:
        logging.getLogger(name).setLevel(ours)
    logging.captureWarnings(True)
    return v


def reset_logging() -> None:
    """Undo :func:`setup_logging` (our handler removed, levels back to unset; for tests and for
    programs that embed a command's ``main``)."""
    root = logging.getLogger()
    for h in _handler:
        root.removeHandler(h)
    _handler.clear()
    root.setLevel(logging.WARNING)
    for name in OUR_LOGGERS:
        logging.getLogger(name).setLevel(logging.NOTSET)
    logging.captureWarnings(False)
    _state["verbosity"] = 0


def progress_enabled() -> bool:
    """Whether progress bars and periodic progress lines should be shown (not with ``-q``)."""
    return _state["verbosity"] >= 0


def output(text: str = "") -> None:
    """Write one line of a command's primary output (a table row, a report line) to stdout."""
    print(text, flush=True)


def error_line(prog: str, message: object) -> None:
    """Write a user error as one line ``PROG: error: MESSAGE`` on stderr."""
    text = " ".join(str(message).split("\n"))
    print(f"{prog}: error: {text}", file=sys.stderr, flush=True)


BROKEN_PIPE_EXIT = 141
"""Exit code after the reader of our stdout went away (``| head``), as a shell reports SIGPIPE."""


def after_broken_pipe() -> int:
    """Quietly end a command whose stdout reader went away: no error line, no second error when
    Python flushes stdout at exit. Returns :data:`BROKEN_PIPE_EXIT`."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a real file (tests)
        pass
    return BROKEN_PIPE_EXIT


def log_message(line: str) -> str:
    """The message of a log line in :data:`LOG_FORMAT` (the line itself if it is not one).

    For tools that relay a child command's log lines without its timestamps.
    """
    return _LINE.sub("", line, count=1)
