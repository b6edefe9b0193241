"""Slow references of the treasure-hunt baselines' graph kernels, as they were before the
vectorised versions: the cell connectivity graph by one shapely intersection per STRtree
candidate pair, graph plans by ``single_source_dijkstra`` (every path built), and the
escape chain's closed-loop runs one ``converge`` call at a time. The tests and
``benchmarks/bench_kernels.py`` compare the fast kernels with these bit for bit."""
import networkx as nx
import numpy as np
import shapely

from sensorplan.solvers.potential.escape_chain import converge

HERE = -1  # the temporary graph node of the robot's current position


def connectivity_graph(cells):
    pts = [np.asarray(c.centroid.coords[0]) for c in cells]
    G = nx.Graph()
    for i, p in enumerate(pts):
        G.add_node(i, pos=p)
    tree = shapely.STRtree(cells)
    for i, cell in enumerate(cells):
        for j in tree.query(cell):
            if j <= i:
                continue
            shared = cell.intersection(cells[j])
            if shared.geom_type not in ("LineString", "MultiLineString") or shared.length < 1e-6:
                continue
            mid = np.asarray(shared.interpolate(0.5, normalized=True).coords[0])
            k = len(pts)
            pts.append(mid)
            G.add_node(k, pos=mid)
            G.add_edge(i, k, length=float(np.linalg.norm(pts[i] - mid)))
            G.add_edge(int(j), k, length=float(np.linalg.norm(pts[int(j)] - mid)))
    return G, np.array(pts)


def plan(G, pts, x, free, k, unclassified, goal_node, values, w_V, w_D):
    d = np.linalg.norm(pts - x, axis=1)
    near = np.argsort(d)[:k]
    links = [int(j) for j in near if free.segment_free(x, pts[j])] or [int(near[0])]
    G.add_node(HERE)
    G.add_edges_from((HERE, j, {"length": float(d[j])}) for j in links)
    try:
        dist, paths = nx.single_source_dijkstra(G, HERE, weight="length")
    finally:
        G.remove_node(HERE)
    best, best_R = None, -np.inf
    for i in np.flatnonzero(unclassified > 0.5):
        node = goal_node[int(i)]
        if node in dist and w_V * values[i] - w_D * dist[node] > best_R:
            best, best_R = int(i), w_V * values[i] - w_D * dist[node]
    if best is None:
        return None
    return best, pts[paths[goal_node[best]][1:]]


def converge_all(loop, workspace, qs, settling):
    return [converge(loop, workspace, q, settling) for q in qs]
