"""``python -m tools.experiments composition|prediction ...``."""

from __future__ import annotations

import sys

from tools._cli import dispatch

SUBCOMMANDS = {
    "composition": "tools.experiments.composition",
    "prediction": "tools.experiments.prediction",
}

if __name__ == "__main__":
    sys.exit(dispatch("python -m tools.experiments", __doc__ or "", SUBCOMMANDS))
