"""Information cell decomposition (4.1), a baseline of the treasure hunt.

Following 4.1: the free configuration space (the workspace shrunk by the robot radius minus
every C-obstacle; headings do not matter for a disc robot) is split into the part covered by
C-targets (observation cells, positive information value) and the rest (void cells); each
part is decomposed into convex cells by a constrained Delaunay triangulation (shapely).
The C-target of a target is taken at its goal heading ``beta_i`` seen from the start
(:func:`~sensorplan.models.geometry.target_goal`). The connectivity graph joins the
centroids of cells that share an edge through the midpoint of the shared edge (arcs weigh
their length); A* (networkx) and the (4.4) target choice then drive the robot as for IRD
(:func:`sensorplan.solvers.potential.baselines.ird.follow_graph`).
"""
from __future__ import annotations

import networkx as nx
import numpy as np
import shapely
from shapely import GeometryType, Point

from sensorplan.models.geometry import Robot, Workspace, target_goal
from sensorplan.solvers.potential.baselines.ird import follow_graph

LINESTRING, MULTILINESTRING = int(GeometryType.LINESTRING), int(GeometryType.MULTILINESTRING)


def decompose(workspace: Workspace, robot: Robot, slices) -> tuple[list, list]:
    """Convex observation cells (inside the C-target ``slices``) and void cells of the free space."""
    observed, void = decompose_pieces(workspace, robot, slices)
    return [t for piece, _ in observed for t in piece], [t for piece, _ in void for t in piece]


def decompose_pieces(workspace: Workspace, robot: Robot, slices) -> tuple[list, list]:
    """:func:`decompose` with the cells of each polygon of the observed and void regions kept
    together: ``(observed, void)``, each a list of ``(triangles, complete)`` per polygon, ``complete``
    when no triangle of its triangulation was dropped as degenerate."""
    free = workspace.bounds.buffer(-robot.radius)
    if workspace.obstacles:
        free = free.difference(shapely.union_all(list(workspace.c_obstacles(robot.radius))))
    observed = free.intersection(shapely.union_all(list(slices))) if slices else shapely.Polygon()
    void = free.difference(observed)

    def triangles(region):
        out = []
        for piece in getattr(region, "geoms", [region]):
            if piece.geom_type == "Polygon" and piece.area > 1e-6:
                every = shapely.constrained_delaunay_triangles(piece).geoms
                kept = [t for t in every if t.area > 1e-6]
                out.append((kept, len(kept) == len(every)))
        return out

    return triangles(observed), triangles(void)


def connectivity_graph(cells, groups=None) -> tuple[nx.Graph, np.ndarray]:
    """Nodes: cell centroids and midpoints of shared edges; arcs: centroid-midpoint segments.

    Two cells are joined when their intersection is a line of positive length (a shared edge
    or part of one). The candidate pairs are the cells whose geometries intersect (STRtree with
    the ``intersects`` predicate), their intersections computed in one vectorised shapely call;
    the midpoints are numbered in the order of the pairs (cell ``i`` ascending, then the tree's
    order of its neighbours).

    ``groups`` (optional, one integer per cell) marks the cells of one complete triangulation of a
    polygon with a common id >= 0 (-1: none). Two triangles of a complete (conforming) triangulation
    meet in a shared edge, a shared vertex or not at all, so a pair of one group sharing fewer
    than two vertices cannot meet along a line; its intersection is not computed.
    """
    pts = [np.asarray(c.centroid.coords[0]) for c in cells]
    G = nx.Graph()
    for i, p in enumerate(pts):
        G.add_node(i, pos=p)
    if not cells:
        return G, np.array(pts)
    first, second = shapely.STRtree(cells).query(cells, predicate="intersects")
    later = second > first
    first, second = first[later], second[later]
    array = np.array(cells, dtype=object)
    if groups is not None:
        first, second = _may_share_an_edge(array, np.asarray(groups), first, second)
    shared = shapely.intersection(array[first], array[second])
    lines = np.isin(shapely.get_type_id(shared), (LINESTRING, MULTILINESTRING)) & ~(shapely.length(shared) < 1e-6)
    mids = shapely.get_coordinates(shapely.line_interpolate_point(shared[lines], 0.5, normalized=True))
    for i, j, mid in zip(first[lines].tolist(), second[lines].tolist(), mids):
        k = len(pts)
        pts.append(mid)
        G.add_node(k, pos=mid)
        G.add_edge(i, k, length=float(np.linalg.norm(pts[i] - mid)))
        G.add_edge(j, k, length=float(np.linalg.norm(pts[j] - mid)))
    return G, np.array(pts)


def _may_share_an_edge(array: np.ndarray, groups: np.ndarray, first: np.ndarray, second: np.ndarray):
    """The pairs ``(first, second)`` without those of one group sharing fewer than two vertices."""
    if not np.all(shapely.get_num_coordinates(array) == 4):  # not all triangles: keep every pair
        return first, second
    vertices = shapely.get_coordinates(array).reshape(-1, 4, 2)[:, :3]
    same = (groups[first] == groups[second]) & (groups[first] >= 0)
    a, b = vertices[first[same]], vertices[second[same]]
    shared = np.all(a[:, :, None, :] == b[:, None, :, :], axis=3).sum(axis=(1, 2))
    keep = ~same
    keep[same] = shared >= 2
    return first[keep], second[keep]


def run_cell_decomposition(workspace: Workspace, chi0, assigned, horizon: float, rng=None,
                           w_V: float = 100.0, w_D: float = 1.0, dt: float = 0.05) -> tuple[dict, np.ndarray]:
    """Drive one robot through the information cell decomposition for ``horizon`` s."""
    robot = Robot()
    goals = {i: target_goal(workspace.targets[i], robot, chi0[:2], workspace) for i in assigned}
    observed, void = decompose_pieces(workspace, robot, [g.slice for g in goals.values()])
    pieces = observed + void
    cells = [t for piece, _ in pieces for t in piece]
    groups = np.concatenate([np.full(len(piece), k if complete else -1) for k, (piece, complete) in enumerate(pieces)]
                            + [np.zeros(0, int)]).astype(int)
    G, pts = connectivity_graph(cells, groups)
    tree = shapely.STRtree(cells)
    pts_list = list(pts)

    def attach(xy):
        """Add ``xy`` as a node joined to the centroid of its cell (or of the nearest cell)."""
        k = len(pts_list)
        pts_list.append(np.asarray(xy, float))
        G.add_node(k, pos=pts_list[-1])
        hit = [int(j) for j in tree.query(Point(xy)) if cells[int(j)].buffer(1e-9).contains(Point(xy))]
        j = hit[0] if hit else int(tree.nearest(Point(xy)))
        G.add_edge(k, j, length=float(np.linalg.norm(pts_list[j] - pts_list[k])))
        return k

    goal_node = {i: attach(goals[i].xi) for i in assigned}
    return follow_graph(workspace, chi0, assigned, horizon, G, np.array(pts_list), goal_node, goals,
                        w_V, w_D, dt=dt)
