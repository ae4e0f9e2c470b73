"""Small hand-made skyway networks for the composition tests."""

from __future__ import annotations

from companion.core.model import DeliveryWindow, Request
from companion.core.skyway import SkywayNetwork, SkywayNode, offset_deg


def line_network(
    lengths_m: tuple[float, ...] = (2000.0, 2000.0, 2000.0), pads: int = 5
) -> SkywayNetwork:
    """Nodes 0..n on a west-east line joined by segments of the given lengths."""
    nodes = []
    east = 0.0
    for i in range(len(lengths_m) + 1):
        lat, lon = offset_deg(40.75, -73.98, 0.0, east)
        nodes.append(SkywayNode(i, lat, lon, pads))
        if i < len(lengths_m):
            east += lengths_m[i]
    segs = tuple((i, i + 1, lengths_m[i]) for i in range(len(lengths_m)))
    return SkywayNetwork(tuple(nodes), segs)


def request(
    src: int,
    dst: int,
    packages: tuple[float, ...] = (0.5, 0.5),
    window: tuple[float, float] = (0.0, 1e5),
    rid: int = 1,
) -> Request:
    """A request with a wide window by default."""
    return Request(rid, src, dst, packages, DeliveryWindow(*window))
