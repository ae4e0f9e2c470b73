"""Run the runnable examples in the flight core's docstrings."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "energy",
    "charging",
    "model",
    "taxonomy",
    "severity",
    "skyway",
    "skyway_quality",
    "street_graph",
    "requests",
    "flight_phases",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(f"companion.core.{name}")
    result = doctest.testmod(module)
    assert result.failed == 0
