"""The optimal composer's search on large networks (issue 16): same legs as before."""

from __future__ import annotations

import json
from typing import Any

import pytest

from companion.core.compose.optimal import OptimalComposer
from companion.core.energy import PAPER_PROFILE
from tests.companion.core.compose.optimal_fixture import (
    FIXTURE,
    NETWORKS,
    digest,
    network,
    quanzhou_path,
    run_requests,
)


def _fixture() -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(FIXTURE.read_text(encoding="utf-8"))
    return doc


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_optimal_flies_the_recorded_legs(name: str) -> None:
    """Every leg of 200 seeded requests per network equals the one recorded before the change."""
    if name.startswith("quanzhou") and not quanzhou_path().is_file():
        pytest.skip("../shared/data not present")
    rec = _fixture()["networks"][name]
    net = network(name)
    assert digest(net) == rec["digest"], "the fixture network was rebuilt differently"
    got = run_requests(OptimalComposer(net, PAPER_PROFILE), net, NETWORKS[name])
    differ = [rid for rid, legs in rec["requests"].items() if got[rid] != legs]
    assert differ == [], f"{len(differ)} requests fly other legs: {differ[:10]}"
