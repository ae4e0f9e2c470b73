"""Shared helpers for the tools' command lines: one-line errors and sub-command dispatch."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from companion.cli_common import (
    add_common_options,
    after_broken_pipe,
    error_line,
    progress_enabled,
    setup_logging,
)


class ToolError(Exception):
    """An error to report as one line on stderr with a non-zero exit (no traceback)."""


class SubcommandModule(Protocol):
    """A module implementing one sub-command."""

    HELP: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    def run(self, args: argparse.Namespace) -> int: ...


def request_progress(label: str, every_s: float = 2.0) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback drawing ``companion.cli_progress``'s bar on stderr
    (``label``, done/total requests, elapsed, ETA; on a non-terminal a plain line at most every
    ``every_s`` seconds). The bar is created on the first call and closed when ``done`` reaches
    ``total``."""
    from companion.cli_progress import Progress

    if not progress_enabled():
        return lambda done, total: None

    bar: dict[int, Progress] = {}

    def progress(done: int, total: int) -> None:
        p = bar.get(total)
        if p is None:
            for old in bar.values():
                old.close()
            bar.clear()
            p = bar[total] = Progress(total, label, unit="requests", every_s=every_s)
        p.update(done)
        if done >= total:
            p.close()

    return progress


def float_list(text: str) -> list[float]:
    """``argparse`` type for comma-separated numbers (``"0,0.5,1"``)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


def tool_parser(prog: str, doc: str | None) -> tuple[argparse.ArgumentParser, Any]:
    """A parser for ``python -m tools.<name>`` with required sub-commands; returns (parser, sub)."""
    parser = argparse.ArgumentParser(
        prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    return parser, sub


def run_guarded(fn: Callable[[], int], prog: str) -> int:
    """Run ``fn``; turn expected errors into ``prog: error: ...`` on stderr and exit code 2."""
    try:
        return fn()
    except KeyboardInterrupt:
        error_line(prog, "interrupted")
        return 130
    except BrokenPipeError:
        return after_broken_pipe()
    except (ToolError, OSError, ValueError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        error_line(prog, msg)
        return 2


def run_subcommand(parser: argparse.ArgumentParser, argv: Sequence[str] | None, prog: str) -> int:
    """Parse ``argv`` with ``parser`` (whose sub-commands set ``func``), set up logging and run
    the chosen sub-command under :func:`run_guarded`."""
    args = parser.parse_args(argv)
    setup_logging(args)
    return run_guarded(lambda: int(args.func(args)), f"{prog} {args.command}")


def dispatch(
    prog: str, description: str, subcommands: dict[str, str], argv: Sequence[str] | None = None
) -> int:
    """Build ``prog SUBCOMMAND ...`` from modules named in ``subcommands`` (name -> module path).

    Each module provides ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``. Modules are
    imported lazily so one sub-command's heavy imports (torch) do not slow the others.
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    argv_list = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv_list if not a.startswith("-")), None)
    modules: dict[str, SubcommandModule] = {}
    for name, module_path in subcommands.items():
        if chosen == name:
            module: SubcommandModule = importlib.import_module(module_path)
            modules[name] = module
            p = sub.add_parser(name, help=module.HELP, description=module.HELP)
            module.add_arguments(p)
        else:
            sub.add_parser(name, help=f"see `{prog} {name} --help`")
    add_common_options(parser)
    args = parser.parse_args(argv_list)
    setup_logging(args)
    mod = modules[args.command]
    return run_guarded(lambda: mod.run(args), f"{prog} {args.command}")
