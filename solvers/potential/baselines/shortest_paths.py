"""Dijkstra's shortest paths on a fixed networkx graph, compiled, with networkx's exact tie rule.

The graph planners (IRD, cell decomposition) run Dijkstra (4.2) from the robot's position
at every replan, on graphs of up to ~15 000 nodes; networkx's pure-Python loop was most of
their planning time. :class:`AdjacencyArrays` copies a graph's adjacency once into arrays
(each node's neighbours in the order of its adjacency dict, as networkx iterates them) and
:meth:`AdjacencyArrays.dijkstra` runs networkx's ``_dijkstra_multisource`` algorithm on them
in compiled code (numba): the same heap keys ``(distance, push counter)``, the same
neighbour order and the same float additions, so the distances and the first predecessor of
every node (the one networkx's paths follow) are bit for bit networkx's. Hand-written
because neither networkx nor scipy's ``csgraph`` (which can pick another predecessor on an
exact tie and drops zero-length arcs) gives these predecessors fast.
"""
from __future__ import annotations

import networkx as nx
import numpy as np
from numba import njit

__all__ = ["AdjacencyArrays"]


class AdjacencyArrays:
    """The adjacency of a networkx graph as arrays (compressed rows), for repeated searches.

    Parameters
    ----------
    graph : networkx.Graph
        Undirected graph whose edges carry their length (m) in the data key ``weight``
        (a missing key weighs 1, as in networkx). The graph must not change afterwards.
    weight : str
        Edge data key of the arc lengths.
    """

    def __init__(self, graph: nx.Graph, weight: str = "length"):
        self.graph = graph
        self.nodes = list(graph)
        self.index = {node: k for k, node in enumerate(self.nodes)}
        starts, neighbours, lengths = [0], [], []
        for node in self.nodes:
            for other, data in graph._adj[node].items():
                neighbours.append(self.index[other])
                lengths.append(float(data.get(weight, 1)))
            starts.append(len(neighbours))
        self.starts = np.array(starts, dtype=np.int64)
        self.neighbours = np.array(neighbours, dtype=np.int64)
        self.lengths = np.array(lengths, dtype=float)

    def dijkstra(self, links, link_lengths) -> tuple[np.ndarray, np.ndarray]:
        """Shortest distances from a temporary source joined to the nodes ``links`` (in this
        order) by arcs of ``link_lengths``: what networkx's ``dijkstra_predecessor_and_distance``
        gives after adding that source to the graph (its arcs last in each neighbour's adjacency).

        Returns ``(distance (n,), first_predecessor (n,))`` over the graph's nodes in
        :attr:`nodes` order: ``inf`` and -2 for nodes not reached; the predecessor of a node
        reached straight from the source is -1.
        """
        link_index = np.array([self.index[node] for node in links], dtype=np.int64)
        return _dijkstra(self.starts, self.neighbours, self.lengths, link_index,
                         np.asarray(link_lengths, dtype=float))


@njit(cache=True)
def _dijkstra(starts, neighbours, lengths, links, link_lengths):
    """networkx's ``_dijkstra_multisource`` from one extra source node (index ``n``). An arc back
    to the source can only tie its distance 0 (lengths are >= 0), which adds a later
    predecessor to the source and changes nothing returned, so the source's arcs are not
    stored in the neighbours' rows."""
    n = len(starts) - 1
    source = n
    seen = np.full(n + 1, np.inf)
    dist = np.full(n + 1, np.inf)
    done = np.zeros(n + 1, np.bool_)
    first = np.full(n + 1, -2, np.int64)
    capacity = len(neighbours) + len(links) + 1
    heap_d = np.empty(capacity)
    heap_c = np.empty(capacity, np.int64)
    heap_v = np.empty(capacity, np.int64)
    size = 0
    counter = 0
    seen[source] = 0.0
    size = _push(heap_d, heap_c, heap_v, size, 0.0, counter, source)
    counter += 1
    while size > 0:
        d, v = heap_d[0], heap_v[0]
        size = _pop(heap_d, heap_c, heap_v, size)
        if done[v]:
            continue
        done[v] = True
        dist[v] = d
        if v == source:
            row_neighbours, row_lengths = links, link_lengths
        else:
            row_neighbours = neighbours[starts[v]:starts[v + 1]]
            row_lengths = lengths[starts[v]:starts[v + 1]]
        for k in range(len(row_neighbours)):
            u = row_neighbours[k]
            vu_dist = dist[v] + row_lengths[k]
            if done[u]:
                if vu_dist < dist[u]:
                    raise ValueError("Contradictory paths found: negative weights?")
            elif vu_dist < seen[u]:  # also the first visit: seen[u] is inf
                seen[u] = vu_dist
                size = _push(heap_d, heap_c, heap_v, size, vu_dist, counter, u)
                counter += 1
                first[u] = v
    first[first == source] = -1
    return dist[:n], first[:n]


@njit(cache=True)
def _less(heap_d, heap_c, i, j):
    return heap_d[i] < heap_d[j] or (heap_d[i] == heap_d[j] and heap_c[i] < heap_c[j])


@njit(cache=True)
def _swap(heap_d, heap_c, heap_v, i, j):
    heap_d[i], heap_d[j] = heap_d[j], heap_d[i]
    heap_c[i], heap_c[j] = heap_c[j], heap_c[i]
    heap_v[i], heap_v[j] = heap_v[j], heap_v[i]


@njit(cache=True)
def _push(heap_d, heap_c, heap_v, size, d, c, v):
    """Insert ``(d, c, v)`` into the binary min-heap of the first ``size`` entries; the new size."""
    i = size
    heap_d[i], heap_c[i], heap_v[i] = d, c, v
    while i > 0:
        parent = (i - 1) // 2
        if not _less(heap_d, heap_c, i, parent):
            break
        _swap(heap_d, heap_c, heap_v, i, parent)
        i = parent
    return size + 1


@njit(cache=True)
def _pop(heap_d, heap_c, heap_v, size):
    """Remove the smallest ``(distance, counter)`` entry (the root); the new size."""
    size -= 1
    _swap(heap_d, heap_c, heap_v, 0, size)
    i = 0
    while True:
        left, smallest = 2 * i + 1, i
        if left < size and _less(heap_d, heap_c, left, smallest):
            smallest = left
        if left + 1 < size and _less(heap_d, heap_c, left + 1, smallest):
            smallest = left + 1
        if smallest == i:
            return size
        _swap(heap_d, heap_c, heap_v, i, smallest)
        i = smallest
