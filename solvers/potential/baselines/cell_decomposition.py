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
    free = workspace.bounds.buffer(-robot.radius)
    if workspace.obstacles:
        free = free.difference(shapely.union_all(list(workspace.c_obstacles(robot.radius))))
    observed = free.intersection(shapely.union_all(list(slices))) if slices else shapely.Polygon()
    void = free.difference(observed)

    def triangles(region):
        out = []
        for piece in getattr(region, "geoms", [region]):
            if piece.geom_type == "Polygon" and piece.area > 1e-6:
                out += [t for t in shapely.constrained_delaunay_triangles(piece).geoms if t.area > 1e-6]
        return out

    return triangles(observed), triangles(void)


def connectivity_graph(cells) -> tuple[nx.Graph, np.ndarray]:
    """Nodes: cell centroids and midpoints of shared edges; arcs: centroid-midpoint segments.

    Two cells are joined when their intersection is a line of positive length (a shared edge
    or part of one). The candidate pairs are the cells whose geometries intersect (STRtree with
    the ``intersects`` predicate), their intersections computed in one vectorised shapely call;
    the midpoints are numbered in the order of the pairs (cell ``i`` ascending, then the tree's
    order of its neighbours).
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


def run_cell_decomposition(workspace: Workspace, chi0, assigned, horizon: float, rng=None,
                           w_V: float = 100.0, w_D: float = 1.0, dt: float = 0.05) -> tuple[dict, np.ndarray]:
    """Drive one robot through the information cell decomposition for ``horizon`` s."""
    robot = Robot()
    goals = {i: target_goal(workspace.targets[i], robot, chi0[:2], workspace) for i in assigned}
    observed, void = decompose(workspace, robot, [g.slice for g in goals.values()])
    cells = observed + void
    G, pts = connectivity_graph(cells)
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
