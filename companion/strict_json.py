"""Strict JSON: NaN and infinities become ``null`` (result files, the swarm protocol).

Python's :mod:`json` writes ``NaN``/``Infinity`` by default, which strict parsers (browsers,
``jq``, most languages) reject. The tools' result files and the companions' status and plan
messages go through :func:`finite`; :func:`dumps` also refuses any left (``allow_nan=False``).

Examples
--------
>>> finite({"a": float("nan"), "b": [1.0, float("inf")], "c": (2, "x")})
{'a': None, 'b': [1.0, None], 'c': [2, 'x']}
>>> dumps({"m": float("nan")})
'{"m": null}'
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` (tuples become lists)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def dumps(obj: Any, **kw: Any) -> str:
    """:func:`json.dumps` of :func:`finite` ``(obj)``, strict (``allow_nan=False``)."""
    return json.dumps(finite(obj), allow_nan=False, **kw)
