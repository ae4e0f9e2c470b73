"""The experiments' fold rule, kept in :mod:`companion.features.folds` (the companion's offline
detector fitting uses it too, and ``companion`` never imports ``tools``); re-exported here."""

from companion.features.folds import (
    Split,
    day_folds,
    day_of,
    fault_folds,
    inner_splits,
    outer_splits,
)

__all__ = ["Split", "day_folds", "day_of", "fault_folds", "inner_splits", "outer_splits"]
