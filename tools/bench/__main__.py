"""``python -m tools.bench composer|mock|companion|replay|ood|envelope|energy ...`` (installed:
``failsentient bench ...``): print measured figures."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from tools._cli import dispatch

PROG = "python -m tools.bench"
SUBCOMMANDS = {
    "composer": "tools.bench.composer",
    "mock": "tools.bench.mock",
    "companion": "tools.bench.companion",
    "replay": "tools.bench.replay",
    "ood": "tools.bench.ood",
    "envelope": "tools.bench.envelope",
    "energy": "tools.bench.energy",
}


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    return dispatch(prog, __doc__ or "", SUBCOMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
