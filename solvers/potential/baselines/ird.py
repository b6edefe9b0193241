"""Information roadmap deployment (IRD), the PRM baseline of 4.2 (4.1)-(4.4).

Milestones (positions; the disc robot's C-obstacles do not depend on heading) are drawn
by hybrid sampling: with probability ``v1`` from ``p_V`` (4.1), proportional to the
information value on the C-targets (a target's C-target slice ring, sampled uniformly
inside ``T_i`` buffered by the FOV reach, weighted by ``V_i``); with probability ``v2``
uniformly on ``W``; otherwise from the Gaussian narrow-passage sampler (a uniform point
and a normal neighbour, kept when exactly one of them collides; their midpoint is the
milestone). Each milestone is joined to its ``k`` nearest neighbours by a straight segment
that keeps the disc robot clear (swept-disc test); arcs weigh their length (4.2), and
networkx A* (Euclidean heuristic) finds shortest paths.

Online use in the treasure hunt: from the current node the robot picks the unclassified
target maximising ``R = w_V V_i - w_D D`` (4.4, ``D`` the A* distance (4.2) to the node
nearest the target's goal centre, ``V`` the value it collects (4.3)) and follows the
A* path waypoint by waypoint with the switched controller as local planner, measuring
targets whose C-target it enters.
"""
from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
import shapely
from shapely import LineString, Point
from shapely.strtree import STRtree

from sensorplan.models.geometry import Robot, Workspace
from sensorplan.solvers.potential.controller import target_goal
from sensorplan.solvers.potential.baselines.shortest_paths import AdjacencyArrays
from sensorplan.solvers.potential.baselines.waypoint_legs import WaypointRobot


@dataclass(frozen=True)
class IRDParameters:
    n_milestones: int = 300
    v1: float = 0.4
    v2: float = 0.4
    k: int = 8
    gaussian_sd: float = 1.5
    w_V: float = 100.0
    w_D: float = 1.0
    leg_time: float = 8.0


class FreeSpace:
    """Collision tests for the disc robot against the obstacles (shapely STRtree)."""

    def __init__(self, workspace: Workspace, robot: Robot, margin: float = 0.1):
        self.ws = workspace
        self.r = robot.radius + margin
        self.tree = STRtree(list(workspace.obstacles)) if workspace.obstacles else None

    def point_free(self, p) -> bool:
        if not (self.r < p[0] < self.ws.width - self.r and self.r < p[1] < self.ws.height - self.r):
            return False
        if self.tree is None:
            return True
        disc = Point(p).buffer(self.r, quad_segs=8)
        return not any(self.ws.obstacles[i].intersects(disc) for i in self.tree.query(disc))

    def segment_free(self, a, b) -> bool:
        if self.tree is None:
            return True
        swept = LineString([a, b]).buffer(self.r, quad_segs=8)
        return not any(self.ws.obstacles[i].intersects(swept) for i in self.tree.query(swept))

    def segments_free(self, starts, ends) -> np.ndarray:
        """:meth:`segment_free` of the segments ``starts[k] -> ends[k]`` ((n, 2) each), vectorised."""
        n = len(starts)
        if self.tree is None:
            return np.ones(n, bool)
        swept = shapely.buffer(shapely.linestrings(np.stack([starts, ends], axis=1)), self.r, quad_segs=8)
        segment, obstacle = self.tree.query(swept)
        hit = shapely.intersects(self.ws.obstacle_array[obstacle], swept[segment])
        return ~np.bincount(segment[hit], minlength=n).astype(bool)


def hybrid_samples(workspace: Workspace, free: FreeSpace, rng: np.random.Generator, p: IRDParameters,
                   reach: float = 2.0) -> np.ndarray:
    """Milestones by the hybrid sampler of 4.2 (``p_V`` (4.1), uniform, Gaussian)."""
    out = []
    w = workspace.values / workspace.values.sum()
    tries = 0
    while len(out) < p.n_milestones and tries < 50 * p.n_milestones:
        tries += 1
        u = rng.uniform()
        if u < p.v1:  # p_V: near a target, proportional to its information value
            i = rng.choice(len(workspace.targets), p=w)
            c = np.asarray(workspace.targets[i].centroid.coords[0])
            q = c + rng.uniform(-1, 1, 2) * (reach + 1.0)
        elif u < p.v1 + p.v2:  # uniform
            q = rng.uniform([0, 0], [workspace.width, workspace.height])
        else:  # Gaussian narrow-passage sampler
            a = rng.uniform([0, 0], [workspace.width, workspace.height])
            b = a + rng.normal(0, p.gaussian_sd, 2)
            if free.point_free(a) == free.point_free(b):
                continue
            q = (a + b) / 2
        if free.point_free(q):
            out.append(q)
    return np.array(out)


def build_prm(workspace: Workspace, rng: np.random.Generator, p: IRDParameters = IRDParameters(),
              robot: Robot = Robot(), extra=()) -> tuple[nx.Graph, np.ndarray]:
    """The IRD roadmap: hybrid milestones (plus ``extra`` points) joined to k nearest neighbours."""
    free = FreeSpace(workspace, robot)
    pts = hybrid_samples(workspace, free, rng, p)
    if len(extra):
        pts = np.vstack([np.asarray(extra, float).reshape(-1, 2), pts])
    G = nx.Graph()
    for i, q in enumerate(pts):
        G.add_node(i, pos=q)
    neighbours = [(i, np.linalg.norm(pts - q, axis=1)) for i, q in enumerate(pts)]
    pairs = [(i, int(j)) for i, d in neighbours for j in np.argsort(d)[1:p.k + 1]]
    clear = free.segments_free(pts[[i for i, _ in pairs]], pts[[j for _, j in pairs]]) if pairs else []
    for (i, j), ok in zip(pairs, clear):
        if ok and not G.has_edge(i, j):
            G.add_edge(i, j, length=float(neighbours[i][1][j]))  # (4.2)
    return G, pts


def run_ird(workspace: Workspace, chi0, assigned, horizon: float, rng: np.random.Generator,
            p: IRDParameters = IRDParameters(), dt: float = 0.05) -> tuple[dict, np.ndarray]:
    """Drive one robot with IRD for ``horizon`` s: ``(measured {target: time}, states (n, 4))``."""
    robot = Robot()
    goals = {i: target_goal(workspace.targets[i], robot, chi0[:2], workspace) for i in assigned}
    extra = [chi0[:2]] + [goals[i].xi for i in assigned]
    G, pts = build_prm(workspace, rng, p, robot, extra)
    goal_node = {i: 1 + k for k, i in enumerate(assigned)}
    return follow_graph(workspace, chi0, assigned, horizon, G, pts, goal_node, goals, p.w_V, p.w_D,
                        p.leg_time, dt)


def follow_graph(workspace: Workspace, chi0, assigned, horizon: float, G: nx.Graph, pts: np.ndarray,
                 goal_node: dict, goals: dict, w_V: float, w_D: float, leg_time: float = 8.0,
                 dt: float = 0.05, lookahead: float = 10.0, k_localise: int = 8) -> tuple[dict, np.ndarray]:
    """Online use of a graph of positions ``pts`` (node ``n`` at ``pts[n]``).

    Each plan starts where the robot actually is: its position joins the graph as a
    temporary node linked by collision-free straight segments to the nearest of its
    ``k_localise`` nearest nodes. Shortest path lengths ``D`` (4.2) from there (Dijkstra,
    networkx; A* with the Euclidean heuristic finds the same paths, one Dijkstra serves
    every target) pick the unclassified target maximising (4.4). The robot follows the
    path with the switched controller, each leg to the farthest waypoint within
    ``lookahead`` m (the width of the local planner's potential basin) that it sees along a
    free straight segment; a leg that ends at ``leg_time`` without reaching its waypoint
    triggers a new plan from the reached position. At the goal node (the centre of the
    target's C-target slice) it turns to the goal heading (4.27); a target still unseen
    then is given up. Targets whose C-target is entered on the way are measured.
    """
    robot = WaypointRobot(workspace, chi0, assigned, dt)
    free = FreeSpace(workspace, robot.planner.robot)
    unclassified = robot.unclassified
    graph = AdjacencyArrays(G, weight="length")
    while robot.t < horizon - dt and unclassified.any():
        path = _plan(graph, pts, robot.chi[:2], free, k_localise, unclassified, goal_node, workspace.values,
                     w_V, w_D)
        if path is None:
            break  # no assigned target reachable on the graph
        best, waypoints = path
        reached_goal = _follow(robot, free, waypoints, goals[best].beta, horizon, leg_time, lookahead,
                               lambda: unclassified[best] < 0.5)
        if reached_goal and unclassified[best] > 0.5 and robot.t < horizon - dt:
            robot.drive(goals[best].xi, goals[best].beta, min(5.0, horizon - robot.t), settle=True)  # (4.27)
            unclassified[best] = 0.0  # give up on it if still unseen
    return robot.result()


def _plan(graph: AdjacencyArrays, pts, x, free: FreeSpace, k: int, unclassified, goal_node, values, w_V, w_D):
    """``(target, waypoints (n, 2))`` maximising (4.4) from position ``x``, or None.

    ``x`` joins the graph as a temporary source linked to the nearest of its ``k`` nearest nodes
    that it sees; the Dijkstra distances (4.2) and first predecessors are networkx's
    (:class:`~sensorplan.solvers.potential.baselines.shortest_paths.AdjacencyArrays`).
    """
    d = np.linalg.norm(pts - x, axis=1)
    near = np.argsort(d)[:k]
    links = [int(j) for j in near if free.segment_free(x, pts[j])] or [int(near[0])]
    dist, first = graph.dijkstra(links, [float(d[j]) for j in links])
    best, best_R = None, -np.inf
    for i in np.flatnonzero(unclassified > 0.5):
        node = graph.index[goal_node[int(i)]]
        if np.isfinite(dist[node]) and w_V * values[i] - w_D * dist[node] > best_R:  # (4.4), V(tau) = V_i (4.3)
            best, best_R = int(i), w_V * values[i] - w_D * dist[node]
    if best is None:
        return None
    return best, pts[_path_from(first, graph.index[goal_node[best]])]


def _path_from(first: np.ndarray, node: int) -> list:
    """The shortest path from the source to ``node`` along the first predecessors (networkx's own
    path; later predecessors are ties), without the source (predecessor -1)."""
    path = [node]
    while first[path[-1]] != -1:
        path.append(int(first[path[-1]]))
    return path[::-1]


def _follow(robot: WaypointRobot, free: FreeSpace, waypoints, beta: float, horizon: float, leg_time: float,
            lookahead: float, abandon) -> bool:
    """Follow ``waypoints`` (shortcutting along free straight segments); True at the last one."""
    k = 0
    while robot.t < horizon - robot.dt and not abandon():
        x = robot.chi[:2]
        ahead = [j for j in range(k, len(waypoints)) if np.linalg.norm(waypoints[j] - x) <= lookahead]
        j = next((j for j in reversed(ahead) if j > k and free.segment_free(x, waypoints[j])), k)
        last = j == len(waypoints) - 1
        heading = beta if last else float(np.arctan2(*(waypoints[j] - x)[::-1]))
        if not robot.drive(waypoints[j], heading, min(leg_time, horizon - robot.t)):
            return False  # the leg timed out short of its waypoint: plan again from here
        if last:
            return True
        k = j + 1
    return False
