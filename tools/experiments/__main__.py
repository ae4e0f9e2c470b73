"""``python -m tools.experiments calibration|composition|detection|detection-ceiling|fleet|
prediction ...`` (installed: ``failsentient experiments ...``)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from tools._cli import dispatch

PROG = "python -m tools.experiments"
SUBCOMMANDS = {
    "calibration": "tools.experiments.calibration",
    "composition": "tools.experiments.composition",
    "prediction": "tools.experiments.prediction",
    "fleet": "tools.experiments.fleet",
    "detection": "tools.experiments.detection",
    "detection-ceiling": "tools.experiments.detection_ceiling",
    "envelope-compare": "tools.experiments.envelope_compare",
}


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    return dispatch(prog, __doc__ or "", SUBCOMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
