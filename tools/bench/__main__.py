"""``python -m tools.bench composer|mock|companion|replay|ood ...``: print measured figures."""

from __future__ import annotations

import sys

from tools._cli import dispatch

SUBCOMMANDS = {
    "composer": "tools.bench.composer",
    "mock": "tools.bench.mock",
    "companion": "tools.bench.companion",
    "replay": "tools.bench.replay",
    "ood": "tools.bench.ood",
}

if __name__ == "__main__":
    sys.exit(dispatch("python -m tools.bench", __doc__ or "", SUBCOMMANDS))
