"""The chaos matrix as a table: rows against the fault-free run, as text, markdown and JSON."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from tools.chaos.run import Outcome

COLUMNS = (
    "fault", "delivered", "swarm says done", "on time", "delivery s", "vs fault-free s",
    "history rows lost", "feature vectors lost", "warnings", "alerts", "lines", "rejected",
    "injected", "first line",
)  # fmt: skip
"""The table's columns, in order."""


def rows(outcomes: Sequence[Outcome]) -> list[dict[str, Any]]:
    """One dict per outcome keyed by :data:`COLUMNS`; "lost" and "vs" against the fault-free
    row (``fault == "none"``), ``None`` when there is none."""
    base = next((o for o in outcomes if o.fault == "none"), None)
    out = []
    for o in outcomes:
        vs = None
        if base is not None and o.delivery_s is not None and base.delivery_s is not None:
            vs = round(o.delivery_s - base.delivery_s, 1)
        out.append(
            {
                "fault": o.fault,
                "delivered": o.delivered,
                "swarm says done": o.companions_done,
                "on time": o.on_time,
                "delivery s": None if o.delivery_s is None else round(o.delivery_s, 1),
                "vs fault-free s": vs,
                "history rows lost": None if base is None else base.history_rows - o.history_rows,
                "feature vectors lost": (
                    None if base is None else base.feature_vectors - o.feature_vectors
                ),
                "warnings": o.warnings,
                "alerts": o.alerts,
                "lines": o.lines,
                "rejected": o.rejected,
                "injected": o.injected,
                "first line": o.first_line,
            }
        )
    return out


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return str(v)


def markdown(outcomes: Sequence[Outcome]) -> str:
    """The table in markdown, then each fault's description."""
    rs = rows(outcomes)
    head = "| " + " | ".join(COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in COLUMNS) + "|"
    body = ["| " + " | ".join(_cell(r[c]).replace("|", "/") for c in COLUMNS) + " |" for r in rs]
    what = [f"- `{o.fault}`: {o.what}" for o in outcomes]
    return "\n".join([head, sep, *body, "", *what]) + "\n"


def text(outcomes: Sequence[Outcome], first_width: int = 60) -> str:
    """The table in aligned plain text (the first line cut to ``first_width``)."""
    rs = rows(outcomes)
    cells = [[_cell(r[c]) for c in COLUMNS] for r in rs]
    for row in cells:
        row[-1] = row[-1][:first_width]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(COLUMNS)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(COLUMNS, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(line.rstrip() for line in lines) + "\n"


def as_json(outcomes: Sequence[Outcome], seed: int) -> dict[str, Any]:
    """The table and the raw outcomes, for ``--json``."""
    return {
        "seed": seed,
        "rows": rows(outcomes),
        "outcomes": [dataclasses.asdict(o) for o in outcomes],
    }
