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


@pytest.fixture(scope="module")
def mavutil_v2() -> Iterator[None]:
    """pymavlink's ``mavutil`` on MAVLink 2 for the tests that compare against it.

    ``mavutil`` picks its wire version from the ``MAVLINK20`` environment variable; our own code
    needs no environment (``companion.mavlink.dialect``), so only these tests set it, for the
    duration of their module, and it is restored afterwards.
    """
    from pymavlink import mavutil

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MAVLINK20", "1")
        mavutil.set_dialect("all")
        yield
    mavutil.set_dialect("all")
