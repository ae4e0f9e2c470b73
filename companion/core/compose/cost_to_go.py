"""The heuristics' cost-to-go at scale (issue 16): a tight backward Dijkstra over flat arrays.

:meth:`~companion.core.compose.base.FlightModel.remaining_estimate_s` is the remaining time of a
failure-free swarm at base speed stopping at every node: a backward Dijkstra from the
destination whose edge ``x -> y`` costs ``length/v_b + leg_fixed + node_fixed[k_y] +
length * node_per_m[k_y]`` (``k_y`` the pad count of ``y``; no node terms at the destination).
It used to walk networkx's adjacency views; here the network is flattened once per network
object (:func:`backward_graph`: per node index a tuple of ``(neighbour index, length_m)``) and
the search runs over Python lists with the per-node terms looked up by index.

Same floats as before: every relaxation evaluates ``((c + length/v_b) + stop_fixed) +
length * stop_per_m`` in that order (``length/v_b`` once per edge is the same IEEE quotient),
and Dijkstra's labels do not depend on the pop order among equal keys: each final label is the
least evaluated cost over the node's neighbours, and every addition is of a non-negative term,
so a neighbour settled later can never lower it (tested against the old search in
``tests/companion/core/compose/test_cost_to_go.py``).

Examples
--------
>>> from companion.core.skyway import make_network
>>> net = make_network([(0, 40.0, -73.0), (1, 40.01, -73.0), (2, 40.02, -73.0)], [(0, 1), (1, 2)])
>>> g = backward_graph(net)
>>> c = cost_to_go_s(g, g.index[2], 10.0, 5.0, {1: 1.0}, {1: 0.01})
>>> [round(x, 1) for x in c]
[244.5, 116.2, 0.0]
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass

from companion.core.skyway import SkywayNetwork


@dataclass(frozen=True)
class BackwardGraph:
    """A skyway network as flat tuples: node ids, their index, neighbours and pads."""

    ids: tuple[int, ...]
    index: dict[int, int]
    adj: tuple[tuple[tuple[int, float], ...], ...]
    """Per node index: ``(neighbour index, segment length m)`` in the graph's order."""
    pads: tuple[int, ...]


_GRAPHS: dict[int, tuple[SkywayNetwork, BackwardGraph]] = {}


def backward_graph(net: SkywayNetwork) -> BackwardGraph:
    """The flat adjacency of ``net`` (built once per network object from ``net.graph``, so
    the segment lengths are the graph's edge attributes)."""
    hit = _GRAPHS.get(id(net))
    if hit is not None and hit[0] is net:
        return hit[1]
    graph = net.graph
    ids = tuple(graph.nodes)
    index = {v: i for i, v in enumerate(ids)}
    adj = tuple(
        tuple((index[x], float(data["length_m"])) for x, data in graph.adj[v].items()) for v in ids
    )
    pads = tuple(int(graph.nodes[v]["pads"]) for v in ids)
    g = BackwardGraph(ids, index, adj, pads)
    if len(_GRAPHS) > 16:
        _GRAPHS.clear()
    _GRAPHS[id(net)] = (net, g)
    return g


Edges = tuple[tuple[tuple[int, float, float], ...], ...]
"""Per node index: ``(neighbour index, length m, length / speed s)``."""

_EDGES: dict[tuple[int, float], tuple[BackwardGraph, Edges]] = {}


def timed_edges(g: BackwardGraph, speed_m_s: float) -> Edges:
    """``g.adj`` with each segment's cruise time at ``speed_m_s`` (the same quotient the search
    used to compute per relaxation; cached per graph and speed)."""
    key = (id(g), speed_m_s)
    hit = _EDGES.get(key)
    if hit is not None and hit[0] is g:
        return hit[1]
    edges = tuple(tuple((x, length, length / speed_m_s) for x, length in a) for a in g.adj)
    if len(_EDGES) > 16:
        _EDGES.clear()
    _EDGES[key] = (g, edges)
    return edges


def cost_to_go_s(
    g: BackwardGraph,
    dest_ix: int,
    speed_m_s: float,
    leg_fixed_s: float,
    node_fixed_s: Mapping[int, float],
    node_per_m_s: Mapping[int, float],
) -> list[float]:
    """Seconds from every node (by index) to ``dest_ix`` under the stop-everywhere cost above.

    Parameters
    ----------
    g
        :func:`backward_graph` of the network.
    dest_ix
        Index of the destination.
    speed_m_s
        Cruise speed (the base speed).
    leg_fixed_s
        Time every leg adds beyond its cruise (the phases).
    node_fixed_s, node_per_m_s
        Per pad count: the charging makespan per leg (the phases' energy) and per metre flown.

    Returns
    -------
    list[float]
        Per node index, ``inf`` where the destination cannot be reached.
    """
    n = len(g.ids)
    fixed = [leg_fixed_s + node_fixed_s[k] for k in g.pads]
    per_m = [node_per_m_s[k] for k in g.pads]
    fixed[dest_ix] = leg_fixed_s + 0.0
    per_m[dest_ix] = 0.0
    adj = timed_edges(g, speed_m_s)
    dist = [math.inf] * n
    dist[dest_ix] = 0.0
    heap = [(0.0, dest_ix)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        c, y = pop(heap)
        if c > dist[y]:
            continue  # a stale entry (a node is pushed again only with a strictly lower cost)
        stop_fixed = fixed[y]
        stop_per_m = per_m[y]
        for x, length, cruise_s in adj[y]:
            cx = c + cruise_s + stop_fixed + length * stop_per_m
            if cx < dist[x]:
                dist[x] = cx
                push(heap, (cx, x))
    return dist
