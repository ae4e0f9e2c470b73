"""Compatibility imports: the public names of the former single feature module.

The feature code lives in five modules, each with one job:

* :mod:`companion.features.vectors`: ``FEATURES``, ``IDX``, ``FeatureVector``, ``merge_seconds``,
  ``Flight``, ``FeatureError`` (the shared vocabulary, and the MAVLink/ALFA source table);
* :mod:`companion.features.window`: ``FeatureWindow`` (MAVLink messages -> 1-s vectors, sans-IO);
* :mod:`companion.features.alfa`: ``load_processed_folder``, ``load_processed_flight``,
  ``load_raw_flight``, ``LoadReport`` (the ALFA readers);
* :mod:`companion.features.labels`: ``label_rows``, ``flight_labels``, ``LABEL_*`` (the one
  labeller, with the one meaning of ``ttf_s`` and ``uptime_s``);
* :mod:`companion.features.standardise`: ``Standardiser``, ``stack``, ``moments``.

New code imports from those modules; this one only re-exports them for callers not yet updated.
"""

from __future__ import annotations

from companion.features.alfa import (
    FAILURE_STATUS_COLUMN,
    PROCESSED_FEATURES,
    RAW_TOPICS,
    LoadReport,
    load_processed_flight,
    load_processed_folder,
    load_raw_flight,
)
from companion.features.labels import (
    LABEL_EXACT,
    LABEL_LOWER,
    LABEL_UNKNOWN,
    Labels,
    flight_labels,
    label_rows,
)
from companion.features.standardise import Standardiser, moments, stack
from companion.features.vectors import (
    ASPD_ERROR_SCALE,
    FEATURES,
    G_M_S2,
    IDX,
    N_FEATURES,
    WINDOW_S,
    FeatureError,
    FeatureVector,
    Flight,
    FlightsIndexError,
    FloatArray,
    IntArray,
    merge_seconds,
)
from companion.features.window import FeatureWindow, WindowStats, vectors_from_messages

__all__ = [
    "ASPD_ERROR_SCALE",
    "FAILURE_STATUS_COLUMN",
    "FEATURES",
    "G_M_S2",
    "IDX",
    "LABEL_EXACT",
    "LABEL_LOWER",
    "LABEL_UNKNOWN",
    "N_FEATURES",
    "PROCESSED_FEATURES",
    "RAW_TOPICS",
    "WINDOW_S",
    "FeatureError",
    "FeatureVector",
    "FeatureWindow",
    "Flight",
    "FlightsIndexError",
    "FloatArray",
    "IntArray",
    "Labels",
    "LoadReport",
    "Standardiser",
    "WindowStats",
    "flight_labels",
    "label_rows",
    "load_processed_flight",
    "load_processed_folder",
    "load_raw_flight",
    "merge_seconds",
    "moments",
    "stack",
    "vectors_from_messages",
]
