"""``companion.strict_json``: strict JSON (no NaN / Infinity tokens)."""

from __future__ import annotations

import json
import math

import pytest

from companion import strict_json


def test_non_finite_floats_become_null_everywhere() -> None:
    doc = {"a": [math.nan, {"b": -math.inf}], "c": (1.5, math.inf), "d": "NaN", "e": True}
    text = strict_json.dumps(doc, indent=1)
    assert "NaN" not in text.replace('"NaN"', "") and "Infinity" not in text
    assert json.loads(text) == {"a": [None, {"b": None}], "c": [1.5, None], "d": "NaN", "e": True}


def test_finite_documents_are_written_as_json_would() -> None:
    doc = {"x": [1, 2.5, (3, "y")], "z": {"w": None}}
    assert strict_json.dumps(doc, indent=2) == json.dumps(doc, indent=2)


def test_objects_json_cannot_write_still_need_a_default() -> None:
    with pytest.raises(TypeError):
        strict_json.dumps({"o": object()})
    assert strict_json.dumps({"o": object()}, default=lambda o: "obj") == '{"o": "obj"}'
