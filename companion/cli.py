"""``companion``: command-line entry point."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (sub-commands are added as their issues land)."""
    return argparse.ArgumentParser(prog="companion", description=__doc__)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    build_parser().parse_args(argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
