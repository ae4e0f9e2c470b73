"""Recorded legs of the optimal composer, for the equivalence test of the scaled search.

The fixture (``fixtures/optimal_legs.json``) was written by the optimal composer *before* the
search was changed for large networks (issue 16), with::

    .venv/bin/python -m tests.companion.core.compose.optimal_fixture

``--compare`` counts the requests whose legs differ from the recorded ones under the default
tie rule (``tie_rule="first"``; the legacy rule flies them all, see ``test_optimal_scale.py``).

``--record-first`` writes ``fixtures/optimal_first_legs.json``: per request a digest of the legs
the default composer flies (``tie_rule="first"``), recorded with the composer *before* the loss
bound (the fifth attempt; commit 1a8e791's ``optimal.py``), so that ``loss_bound_s=0`` can be
checked to fly the same legs (``test_optimal_bound.py``).

The legacy fixture holds, per network and request, every leg
:func:`companion.core.sim.run_mission` flew with the optimal composer under the experiment's
seeded failures (noisy predictions): a request whose legs are all identical went through
identical states, so every ``next_leg`` call matched.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.core.compose.base import Composer, Leg
from companion.core.energy import PAPER_PROFILE
from companion.core.requests import RequestParams, generate_requests, nominal_delivery_s
from companion.core.sim import FailureModel, ScenarioPredictor, draw_scenario, run_mission
from companion.core.skyway import (
    BuildParams,
    SkywayError,
    SkywayNetwork,
    default_network,
    dumps_network,
    load_karduni,
)
from companion.core.skyway_quality import auto_build
from companion.paths import data_dir

FIXTURE = Path(__file__).parent / "fixtures" / "optimal_legs.json"
FIRST_FIXTURE = Path(__file__).parent / "fixtures" / "optimal_first_legs.json"
SEED = 1700
NETWORKS: dict[str, int] = {"manhattan208": 200, "quanzhou208": 200}
"""Fixture networks and the number of requests on each."""


def quanzhou_path() -> Path:
    """The Quanzhou edge list of the shared data (may be absent)."""
    return data_dir() / "skyway" / "karduni" / "Quanzhou_Edgelist.csv"


def network(name: str) -> SkywayNetwork:
    """A fixture network: the embedded Manhattan one, or Quanzhou with the builder defaults."""
    if name == "manhattan208":
        return default_network()
    if name == "quanzhou208":
        street = load_karduni(quanzhou_path(), 50)
        return auto_build(street, BuildParams(n_nodes=208), PAPER_PROFILE).network
    raise ValueError(f"unknown fixture network {name!r}")


def digest(net: SkywayNetwork) -> str:
    """A short hash of the network file's bytes (the fixture is only valid for that network)."""
    return hashlib.sha256(dumps_network(net).encode()).hexdigest()[:16]


def leg_record(leg: Leg) -> list[Any]:
    """What is compared of a leg (floats rounded to 1e-6)."""

    def r(x: float) -> float:
        return round(x, 6)

    return [
        leg.to_node,
        list(leg.path),
        [[r(p.duration_s), r(p.speed_m_s)] for p in leg.phases],
        r(leg.wait_before_s),
        r(leg.expected_arrival_s),
        leg.feasible,
        list(leg.planned_route),
        leg.decision.value,
    ]


def legs_digest(legs: list[list[Any]]) -> str:
    """A short hash of a request's leg records (:func:`leg_record`)."""
    return hashlib.sha256(json.dumps(legs, separators=(",", ":")).encode()).hexdigest()[:16]


def run_requests(
    composer: Composer, net: SkywayNetwork, n_requests: int, ids: Sequence[int] | None = None
) -> dict[str, list[list[Any]]]:
    """Request id -> the legs ``composer`` flies, under the experiment's seeded failures."""
    profile = PAPER_PROFILE
    reqs = generate_requests(net, profile, RequestParams(n_requests=n_requests, seed=SEED))
    model = FailureModel()
    out: dict[str, list[list[Any]]] = {}
    for req in reqs:
        if ids is not None and req.request_id not in ids:
            continue
        try:
            path = net.shortest_path(req.source_node, req.destination_node)
            nominal = nominal_delivery_s(net, profile, path, req.packages_kg)
        except SkywayError:
            nominal = 0.0
        scen = draw_scenario(model, req, nominal, SEED)
        res = run_mission(composer, net, profile, req, ScenarioPredictor(profile, scen), scen.true)
        out[str(req.request_id)] = [leg_record(leg) for leg in res.legs]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Record the fixture with the optimal composer as it is now (``--compare``: count the
    requests the default tie rule flies differently)."""
    from companion.core.compose.optimal import OptimalComposer

    if "--compare" in (sys.argv[1:] if argv is None else argv):
        rec = json.loads(FIXTURE.read_text(encoding="utf-8"))["networks"]
        for name, n in NETWORKS.items():
            net = network(name)
            got = run_requests(OptimalComposer(net, PAPER_PROFILE), net, n)
            other = [rid for rid, legs in rec[name]["requests"].items() if got[rid] != legs]
            print(f"{name}: {len(other)} of {n} requests fly other legs: {other}")
        return 0

    if "--record-first" in (sys.argv[1:] if argv is None else argv):
        first: dict[str, Any] = {"seed": SEED, "networks": {}}
        for name, n in NETWORKS.items():
            if name.startswith("quanzhou") and not quanzhou_path().is_file():
                continue
            net = network(name)
            got = run_requests(OptimalComposer(net, PAPER_PROFILE), net, n)
            first["networks"][name] = {
                "digest": digest(net),
                "requests": {rid: legs_digest(legs) for rid, legs in got.items()},
            }
        FIRST_FIXTURE.write_text(json.dumps(first, indent=0) + "\n", encoding="utf-8")
        return 0

    doc: dict[str, Any] = {"seed": SEED, "networks": {}}
    for name, n in NETWORKS.items():
        net = network(name)
        legs = run_requests(OptimalComposer(net, PAPER_PROFILE), net, n)
        doc["networks"][name] = {"digest": digest(net), "requests": legs}
        print(f"{name}: {n} requests, {sum(map(len, legs.values()))} legs", file=sys.stderr)
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
