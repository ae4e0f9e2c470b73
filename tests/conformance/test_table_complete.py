"""Every conformance row is asserted on the mock and (unless it says why not) the companion."""

from __future__ import annotations

import importlib
import pkgutil

import tests.conformance as pkg
from tests.conformance.rows import COVERED, ROWS


def _import_all() -> None:
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("test_") and info.name != "test_table_complete":
            importlib.import_module(f"{pkg.__name__}.{info.name}")


def test_every_row_names_a_source() -> None:
    for row_id, row in ROWS.items():
        assert row.source.strip(), row_id
        assert row.behaviour.strip(), row_id


def test_every_row_is_covered() -> None:
    _import_all()
    missing = []
    for row_id, row in ROWS.items():
        if (row_id, "mock") not in COVERED:
            missing.append(f"{row_id}: mock")
        if row.companion is True and (row_id, "companion") not in COVERED:
            missing.append(f"{row_id}: companion")
    assert not missing, "conformance rows without a test: " + ", ".join(missing)
