"""Suite-wide settings.

Under CI (``CI`` set, as ``.ci/run`` runs) hypothesis draws its examples deterministically, so a
run is repeatable and a red CI always means a reproducible failure; locally it explores freely.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

from companion.cli_common import reset_logging

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("dev", print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(autouse=True)
def _fresh_logging() -> Iterator[None]:
    """A command's ``main()`` configures logging (``companion.cli_common``); undo it after each
    test so that one test's ``-q``/``-v`` or handler never leaks into the next."""
    yield
    reset_logging()
