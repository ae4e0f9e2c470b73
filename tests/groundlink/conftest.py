"""Shared fixtures: the real tlogs (skipped when the shared data folder is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.paths import data_dir


def _tlog(name: str) -> Path:
    path = data_dir() / "tlogs" / name
    if not path.is_file():
        pytest.skip(f"real tlog {path} not available")
    return path


@pytest.fixture
def tlog_data_0() -> Path:
    """MAVProxy-style tlog, 1,426 messages."""
    return _tlog("tlog_data_0.tlog")


@pytest.fixture
def small_tlog() -> Path:
    """QGroundControl tlog, 35,912 messages."""
    return _tlog("small.tlog")
