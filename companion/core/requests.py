"""SDaaS requests: seeded generation, validation, and the nominal (no-failure) delivery time.

Examples
--------
>>> from companion.core.skyway import default_network
>>> from companion.core.energy import PAPER_PROFILE
>>> reqs = generate_requests(default_network(), PAPER_PROFILE, RequestParams(n_requests=3, seed=1))
>>> len(reqs), all(1 <= len(r.packages_kg) <= 5 for r in reqs)
(3, True)
>>> all(r.total_payload_kg <= 2.5 for r in reqs)
True
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.charging import node_time_s
from companion.core.energy import LANDING_RESERVE_PCT, DroneProfile
from companion.core.flight_phases import DEFAULT_PHASES, FlightPhases, leg_overhead_pct, overhead_s
from companion.core.model import DeliveryWindow, Request
from companion.core.severity import consumption_pct_per_s
from companion.core.skyway import SkywayError, SkywayNetwork


class RequestError(ValueError):
    """A request that cannot be served: unknown nodes, no path, payload over the limits."""


@dataclass(frozen=True)
class RequestParams:
    """How requests are drawn. The window is placed around the nominal delivery time."""

    n_requests: int = 1700
    max_packages: int = 5
    max_total_kg: float = 2.5
    min_package_kg: float = 0.1
    early_slack: float = 0.25
    late_slack: float = 0.10
    late_margin_s: float = 60.0
    seed: int = 1700


def validate_request(
    net: SkywayNetwork,
    profile: DroneProfile,
    request: Request,
    max_packages: int = 5,
    max_total_kg: float = 2.5,
) -> None:
    """Raise :class:`RequestError` naming the first problem with ``request``."""
    rid = request.request_id
    if not request.packages_kg:
        raise RequestError(f"request {rid}: no packages")
    if len(request.packages_kg) > max_packages:
        raise RequestError(
            f"request {rid}: {len(request.packages_kg)} packages, at most {max_packages}"
        )
    for w in request.packages_kg:
        if not 0.0 < w <= profile.max_payload_kg:
            raise RequestError(
                f"request {rid}: package of {w} kg outside (0, {profile.max_payload_kg}] kg"
            )
    if request.total_payload_kg > max_total_kg + 1e-9:
        raise RequestError(
            f"request {rid}: payload {request.total_payload_kg:.2f} kg over {max_total_kg} kg"
        )
    if request.source_node == request.destination_node:
        raise RequestError(f"request {rid}: source and destination are the same node")
    try:
        net.shortest_path(request.source_node, request.destination_node)
    except SkywayError as exc:
        raise RequestError(f"request {rid}: {exc}") from None


def nominal_delivery_s(
    net: SkywayNetwork,
    profile: DroneProfile,
    path: Sequence[int],
    packages_kg: Sequence[float],
    flight: FlightPhases | None = DEFAULT_PHASES,
) -> float:
    """Delivery time along ``path`` with no failures at base speed, recharging at every node.

    Each segment is one leg, pad to pad: take-off, climb and acceleration, the cruise, braking,
    descent and landing of ``flight`` (the composers' arithmetic,
    :func:`companion.core.compose.base.leg_travel_s`), then a full recharge with pad batches.
    """
    v = profile.base_speed_m_s
    rates = [consumption_pct_per_s(profile, v, p) for p in packages_kg]
    fixed_s = 0.0 if flight is None else overhead_s(v, v, flight)
    fixed_pct = [
        0.0 if flight is None else leg_overhead_pct(profile, p, v, v, flight) for p in packages_kg
    ]
    total = 0.0
    for i, (a, b) in enumerate(itertools.pairwise(path)):
        t = net.segment_length_m(a, b) / v
        total += t + fixed_s
        if i < len(path) - 2:
            battery = [100.0 - r * t - f for r, f in zip(rates, fixed_pct, strict=True)]
            total += node_time_s(profile, battery, net.node(b).pads)
    return total


def needs_recharge(
    net: SkywayNetwork,
    profile: DroneProfile,
    request: Request,
    reserve_pct: float = LANDING_RESERVE_PCT,
    flight: FlightPhases | None = DEFAULT_PHASES,
) -> bool:
    """True when the swarm cannot fly the shortest path as one nonstop leg at base speed on one
    charge (its take-off and landing phases included), keeping ``reserve_pct`` for arrival.
    """
    path = net.shortest_path(request.source_node, request.destination_node)
    v = profile.base_speed_m_s
    t = net.path_length_m(path) / v
    worst = max(
        consumption_pct_per_s(profile, v, p) * t
        + (0.0 if flight is None else leg_overhead_pct(profile, p, v, v, flight))
        for p in request.packages_kg
    )
    return worst > 100.0 - reserve_pct


def _draw_packages(rng: random.Random, params: RequestParams) -> tuple[float, ...]:
    n = rng.randint(1, params.max_packages)
    cap = params.max_total_kg / n
    return tuple(round(rng.uniform(params.min_package_kg, cap), 2) for _ in range(n))


def generate_requests(
    net: SkywayNetwork, profile: DroneProfile, params: RequestParams = RequestParams()
) -> list[Request]:
    """Draw ``params.n_requests`` requests with random endpoints and payloads (seeded).

    Each request carries 1..``max_packages`` packages, one per drone, at most ``max_total_kg``
    in all. Its window is ``[nominal·(1-early_slack), nominal·(1+late_slack) + late_margin_s]``
    around the nominal delivery time of :func:`nominal_delivery_s` on the shortest path.
    """
    if params.n_requests < 0:
        raise RequestError("the number of requests must be >= 0")
    rng = random.Random(params.seed)
    ids = [n.node_id for n in net.nodes]
    if len(ids) < 2:
        raise RequestError("the network needs at least two nodes")
    out: list[Request] = []
    for rid in range(params.n_requests):
        src, dst = rng.sample(ids, 2)
        packages = _draw_packages(rng, params)
        try:
            path = net.shortest_path(src, dst)
        except SkywayError:
            path = []
        nominal = nominal_delivery_s(net, profile, path, packages) if path else 3600.0
        window = DeliveryWindow(
            start_s=round(nominal * (1.0 - params.early_slack), 1),
            end_s=round(nominal * (1.0 + params.late_slack) + params.late_margin_s, 1),
        )
        out.append(Request(rid, src, dst, packages, window))
    return out
