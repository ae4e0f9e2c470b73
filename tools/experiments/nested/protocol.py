"""The nested protocol, fixed before any outer score was used for a decision (issue 15).

Recorded in results.json (``nested.protocol``) and docs/prediction.md.
"""

from __future__ import annotations

from typing import Any

OUTER_SCHEMES: tuple[str, ...] = ("fault", "day")
"""Both reported: 4-fold fault-stratified CV and leave-one-flying-day-out (6 folds on ALFA)."""
OUTER_K = 4
INNER_K = 3
"""Inner CV: 3-fold fault-stratified, by flight, inside each outer training set."""
SEEDS: tuple[int, ...] = (0, 1, 2)
"""The winner and the paper's linear regression are refitted on the outer training set with each
seed; figures are mean ± std over these seeds (and over outer folds)."""
WCFL_SEEDS: tuple[int, ...] = (0, 1)
"""Seeds of the NCFL / WCFL simulations (2, not 3: CPU budget on shared cores, 09:01)."""
SELECT_SEED = 0
"""The inner CV runs once per outer fold with this seed (cost: the candidate set is trained 3 x
per outer fold; per-seed selection would triple it)."""
METRIC = (
    "pooled inner time-to-failure MAE (s) over the exact labels of the inner validation flights"
)
TIE_BREAK = "the earlier candidate in declared order"


def describe(candidates: list[str]) -> dict[str, Any]:
    """The protocol as a JSON-able dict."""
    return {
        "outer": {"fault": f"{OUTER_K}-fold stratified by fault", "day": "leave one day out"},
        "inner": f"{INNER_K}-fold stratified by fault, by flight, inside the outer training set",
        "metric": METRIC,
        "tie_break": TIE_BREAK,
        "seeds": list(SEEDS),
        "wcfl_seeds": list(WCFL_SEEDS),
        "select_seed": SELECT_SEED,
        "candidates": candidates,
    }
