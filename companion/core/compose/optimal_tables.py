"""All-pairs tables of a skyway network for the optimal composer (cached per network object).

Floyd-Warshall with next hops, updated in place: within step ``k`` neither row nor column ``k``
can change (``dist[k, k] = 0``), so the in-place update gives exactly the tables of the
out-of-place one (same sums, same comparisons, same ties) at a third of the memory traffic.

Examples
--------
>>> from companion.core.skyway import make_network
>>> net = make_network([(0, 40.0, -73.0), (1, 40.01, -73.0), (2, 40.02, -73.0)], [(0, 1), (1, 2)])
>>> t = net_tables(net)
>>> round(float(t.dist[0, 2])), int(t.nxt[0, 2])
(2224, 1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.skyway import SkywayNetwork

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NetTables:
    """Node ids and index, shortest distances, next hops, pads and adjacency."""

    ids: tuple[int, ...]
    index: dict[int, int]
    dist: FloatArray  # all-pairs shortest distances (m)
    nxt: npt.NDArray[np.int64]  # next hop on the shortest path
    pads: npt.NDArray[np.int64]
    adj: npt.NDArray[np.bool_]  # a segment joins the two nodes


_TABLES: dict[int, tuple[SkywayNetwork, NetTables]] = {}


def net_tables(net: SkywayNetwork) -> NetTables:
    """The tables of ``net`` (computed once per network object)."""
    hit = _TABLES.get(id(net))
    if hit is not None and hit[0] is net:
        return hit[1]
    ids = tuple(n.node_id for n in net.nodes)
    index = {v: i for i, v in enumerate(ids)}
    n = len(ids)
    dist = np.full((n, n), np.inf)
    np.fill_diagonal(dist, 0.0)
    nxt = np.tile(np.arange(n, dtype=np.int64), (n, 1))
    adj = np.zeros((n, n), dtype=bool)
    for a, b, length in net.segments:
        i, j = index[a], index[b]
        adj[i, j] = adj[j, i] = True
        if length < dist[i, j]:
            dist[i, j] = dist[j, i] = length
    via = np.empty_like(dist)
    better = np.empty(dist.shape, dtype=bool)
    for k in range(n):  # Floyd-Warshall with next hops
        np.add(dist[:, k : k + 1], dist[k : k + 1, :], out=via)
        np.less(via, dist, out=better)
        np.copyto(dist, via, where=better)
        np.copyto(nxt, np.broadcast_to(nxt[:, k : k + 1].copy(), nxt.shape), where=better)
    pads = np.array([net.node(v).pads for v in ids], dtype=np.int64)
    tables = NetTables(ids, index, dist, nxt, pads, adj)
    if len(_TABLES) > 16:
        _TABLES.clear()
    _TABLES[id(net)] = (net, tables)
    return tables
