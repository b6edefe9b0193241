"""Information roadmap for escaping local minima (4.28)-(4.29) and its Markov-chain bound
(4.37)-(4.41).

When the IP-controlled robot is trapped (no progress, not in a goal cylinder), milestones
are sampled on a region ``Q`` around it from ``f_q ∝ exp(-U(q))`` (4.29). The local roadmap
``G`` grows from the local minimum ``m_0``: at each round every remaining milestone that the
switched controller (used as local planner) can reach from a node of ``G`` without collision
is added (Fig. 4.4); milestones never connected are discarded. The escape path leads along
``G`` (shortest path, networkx) to the node of lowest potential; the IP controller resumes
from there.

Direct sampling of (4.29): ``U`` is evaluated on a grid of cell size ``resolution`` over the
free part of ``Q`` (one vectorised CasADi call), a cell is drawn with probability
proportional to ``exp(-U)`` times its area and the position is uniform inside it; the
heading is uniform (``U`` does not depend on ``theta``).

Markov chain (4.37)-(4.41): :func:`absorbing_chain` gives ``C = (I - B)^-1``, ``c`` and the
bound ``1/(1 - gamma)`` (4.41); :mod:`sensorplan.solvers.potential.escape_chain` estimates ``B`` row by
row from closed-loop runs (one row per local minimum) and simulates the sampling chain.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
import shapely
from shapely import Point

from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.geometry import Workspace
from sensorplan.models.potential import PotentialParameters, information_potential
from sensorplan.solvers.potential.controller import (
    ClosedLoop, ObstacleSlots, Trajectory, closed_loop, goals_from, simulate)


def is_trapped(traj: Trajectory, window: float = 4.0, tolerance: float = 0.3) -> bool:
    """Local-minimum detection: over the last ``window`` s the robot, in the far mode (4.22),
    moved less than ``tolerance`` m and measured nothing new."""
    if traj.t[-1] < window:
        return False
    recent = traj.t >= traj.t[-1] - window
    if np.any(traj.mode[recent] > 0):
        return False
    if traj.measured and max(traj.measured.values()) >= traj.t[-1] - window:
        return False
    span = traj.chi[recent, :2]
    return bool(np.max(np.linalg.norm(span - span[-1], axis=1)) < tolerance)


@dataclass
class SamplingGrid:
    """``f_q`` (4.29) tabulated on the free cells of ``Q``: centres (n, 2), probabilities (n,)."""

    centres: np.ndarray
    probabilities: np.ndarray
    potential: np.ndarray
    resolution: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` milestones ``[x, y, theta]`` drawn from (4.29)."""
        idx = rng.choice(len(self.centres), size=n, p=self.probabilities)
        jitter = rng.uniform(-0.5, 0.5, size=(n, 2)) * self.resolution
        return np.column_stack([self.centres[idx] + jitter, rng.uniform(-np.pi, np.pi, n)])


#: recent tables of :func:`sampling_grid` (a trapped robot's first table recurs in every trial of a
#: scene) and the potentials they evaluate, keyed by their inputs with the workspace by identity
_GRIDS: OrderedDict = OrderedDict()
_MODELS: OrderedDict = OrderedDict()
_CACHED = 16


def _remember(cache: OrderedDict, key, workspace: Workspace, build):
    """``build()``, or the value kept for ``key`` and this very ``workspace`` object (LRU)."""
    entry = cache.get(key)
    if entry is not None and entry[0] is workspace:
        cache.move_to_end(key)
        return entry[1]
    value = build()
    cache[key] = (workspace, value)
    if len(cache) > _CACHED:
        cache.popitem(last=False)
    return value


def sampling_grid(workspace: Workspace, centre, half_width: float, xi, active=None, resolution: float = 0.25,
                  margin: float = 0.1, params=None, temperature: float | None = None, others=None) -> SamplingGrid:
    """Tabulate ``f_q ∝ exp(-U / temperature)`` (4.29) on the free part of ``Q = centre ± half_width``.

    The default ``temperature`` is ``params.gain``: the toolkit's potential is ``gain`` times
    the printed one, so this is exactly (4.29) applied to the printed potential. ``others``
    (K, 2) are robots standing still: ``U`` includes their barrier (4.15) and cells that
    collide with them are not free. A table is a function of its inputs only; the last few
    are kept (the returned grid is shared: do not modify it).
    """
    def key_of(a):
        return None if a is None else np.asarray(a, float).tobytes()

    key = (id(workspace), key_of(np.asarray(centre, float)[:2]), float(half_width), key_of(xi), key_of(active),
           float(resolution), float(margin), params, temperature, key_of(others))
    return _remember(_GRIDS, key, workspace, lambda: _tabulate(workspace, centre, half_width, xi, active, resolution,
                                                              margin, params, temperature, others))


def _tabulate(workspace: Workspace, centre, half_width: float, xi, active, resolution: float, margin: float,
              params, temperature, others) -> SamplingGrid:
    loop_params = params or PotentialParameters()
    temperature = loop_params.gain if temperature is None else float(temperature)
    if not temperature > 0:
        raise InputError("temperature", "must be positive")
    lo = np.maximum(np.asarray(centre[:2]) - half_width, 0.0)
    hi = np.minimum(np.asarray(centre[:2]) + half_width, [workspace.width, workspace.height])
    # only obstacles within d0 (+ robot radius) of Q enter U on Q (4.14)
    region = shapely.box(*lo, *hi).buffer(loop_params.d0 + 1.0)
    near = [l for l, o in enumerate(workspace.obstacles) if o.intersects(region)]
    local = Workspace(workspace.width, workspace.height, workspace.targets, tuple(workspace.obstacles[l] for l in near),
                      workspace.values)
    others = np.zeros((0, 2)) if others is None else np.asarray(others, float).reshape(-1, 2)
    model = _remember(_MODELS, (id(workspace), tuple(near), loop_params, len(others)),
                      workspace, lambda: information_potential(local, params=loop_params, n_others=len(others)))
    workspace = local
    xs = np.arange(lo[0] + resolution / 2, hi[0], resolution)
    ys = np.arange(lo[1] + resolution / 2, hi[1], resolution)
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    r = model.robot.radius + margin
    free = (pts[:, 0] > r) & (pts[:, 0] < workspace.width - r) & (pts[:, 1] > r) & (pts[:, 1] < workspace.height - r)
    geoms = shapely.points(pts)
    for o in workspace.obstacles:
        free &= shapely.distance(o, geoms) > r
    for xj in others:
        free &= np.linalg.norm(pts - xj, axis=1) > model.robot.radius + r
    pts = pts[free]
    if len(pts) == 0:
        raise InputError("Q", "the sampling region has no free configuration")
    M = len(workspace.targets)
    active = np.ones(M) if active is None else np.asarray(active, float)
    batch = model.value.map(len(pts))
    U = np.asarray(batch(np.column_stack([pts, np.zeros(len(pts))]).T, np.tile(np.asarray(xi)[:, None], len(pts)),
                         np.tile(workspace.values[:, None], len(pts)), np.tile(active[:, None], len(pts)),
                         np.tile(others.reshape(-1, 1), len(pts)))).ravel()
    weights = np.exp(-(U - U.min()) / temperature)  # normalisation of (4.29) cancels the shift
    return SamplingGrid(pts, weights / weights.sum(), U, resolution)


@dataclass
class Roadmap:
    """The local roadmap ``G`` (networkx graph; node 0 is the local minimum ``m_0``)."""

    graph: nx.Graph
    milestones: np.ndarray
    potential: np.ndarray
    edges: dict = field(default_factory=dict)  # (i, j) -> Trajectory of the local planner
    discarded: int = 0

    def escape_path(self) -> list[int]:
        """Shortest path in ``G`` from ``m_0`` to the node of lowest potential."""
        nodes = list(self.graph.nodes)
        goal = min(nodes, key=lambda k: self.potential[k])
        return nx.shortest_path(self.graph, 0, goal, weight="length")


def local_planner(workspace: Workspace, n_vertices: int | None = None, n_slots: int | None = None,
                  n_others: int = 0):
    """The switched controller driving to one milestone (a single-goal potential with obstacles),
    repelled by ``n_others`` other robots (4.15)."""
    n_vertices = n_vertices or max([len(o.exterior.coords) - 1 for o in workspace.obstacles] + [3])
    n_slots = min(5, len(workspace.obstacles)) if n_slots is None else n_slots
    return closed_loop(1, n_slots=n_slots, n_vertices=n_vertices, n_others=n_others)


def connect(planner: ClosedLoop, workspace: Workspace, start_chi, goal_q, t_max: float = 15.0,
            value: float = 0.3, others=None) -> Trajectory | None:
    """Local planner: drive from ``start_chi`` to milestone ``goal_q`` with the switched controller.

    ``others`` (K, 2) are robots waiting in place: the planner (built with ``n_others = K``) is
    repelled by them (4.15) and a leg that touches one is rejected. Returns the trajectory if
    the robot enters the goal cylinder without collision, else None.
    """
    single = Workspace(workspace.width, workspace.height, (Point(goal_q[:2]).buffer(0.1),), workspace.obstacles,
                       np.array([value]))
    xi = np.asarray(goal_q[:2], float)
    beta = np.array([goal_q[2]])
    others = np.zeros((0, 2)) if others is None else np.asarray(others, float).reshape(-1, 2)
    try:
        tr = simulate(planner, single, start_chi, t_final=t_max, xi=xi, beta=beta, measure=False,
                      standing=others, stop_when_near=True)  # used up to its first near step
    except SolverError:
        return None
    hit = np.flatnonzero(tr.mode > 0)
    if hit.size == 0:
        return None
    k = hit[0]
    r = planner.robot.radius
    if len(others) and np.min(np.linalg.norm(tr.chi[:k + 1, None, :2] - others[None], axis=2)) <= 2 * r:
        return None
    positions = shapely.points(tr.chi[:k + 1, :2])
    if np.any(shapely.distance(workspace.obstacle_array[:, None], positions[None, :]) <= r):
        return None
    return Trajectory(tr.t[:k + 1], tr.chi[:k + 1], tr.u[:k + 1], tr.mode[:k + 1], tr.lyap[:k + 1],
                      tr.lyap_dot[:k + 1], tr.rho[:k + 1])


def build_roadmap(workspace: Workspace, chi_trapped, grid: SamplingGrid, rng: np.random.Generator,
                  n_milestones: int = 20, max_link: float = 12.0, planner=None, others=None) -> Roadmap:
    """Grow the local roadmap from the local minimum (Fig. 4.4).

    At each round every milestone still in ``M`` is tried from its nearest node of ``G``
    (within ``max_link`` m); reachable ones join ``G``. Stops when a round adds nothing.
    ``others`` (K, 2) are the other robots, waiting in place during the escape: the local
    planner is repelled by them (4.15) and legs that touch them are rejected.
    """
    others = np.zeros((0, 2)) if others is None else np.asarray(others, float).reshape(-1, 2)
    planner = planner or local_planner(workspace, n_others=len(others))
    sampled = grid.sample(rng, n_milestones)
    milestones = np.vstack([np.asarray(chi_trapped)[:3], sampled])
    U = np.concatenate([[np.inf], _potential_at(grid, sampled[:, :2])])
    G = nx.Graph()
    G.add_node(0)
    states = {0: np.r_[milestones[0], 0.0]}
    remaining = list(range(1, len(milestones)))
    edges = {}
    tried = set()
    added = True
    while remaining and added:
        added = False
        for m in list(remaining):
            nodes = list(G.nodes)
            d = [np.linalg.norm(milestones[n, :2] - milestones[m, :2]) for n in nodes]
            order = np.argsort(d)
            n = nodes[order[0]]
            if d[order[0]] > max_link or (n, m) in tried:
                continue
            tried.add((n, m))
            tr = connect(planner, workspace, states[n], milestones[m], others=others)
            if tr is None:
                continue
            G.add_edge(n, m, length=tr.distance)
            edges[(n, m)] = tr
            states[m] = tr.chi[-1]
            remaining.remove(m)
            added = True
    U[0] = float(grid.potential.max())
    return Roadmap(G, milestones, U, edges, discarded=len(remaining))


def _potential_at(grid: SamplingGrid, points: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(grid.centres[None, :, :] - points[:, None, :], axis=2)
    return grid.potential[np.argmin(d, axis=1)]


# ---------------------------------------------------------------------------
# Markov chain (4.37)-(4.41)
# ---------------------------------------------------------------------------

def basin_of(loop: ClosedLoop, workspace: Workspace, q, t_final: float = 40.0) -> int:
    """Which target the IP controller converges to from ``q`` at rest (-1: a local minimum).

    The heading starts along ``alpha`` (4.23), the steepest-descent direction.
    """
    slots = ObstacleSlots(workspace, loop)
    xi, beta = goals_from(workspace, loop.robot, q[:2])
    out = loop.derivatives(np.r_[q[:2], 0.0, 0.0], xi, workspace.values, np.ones(len(workspace.targets)), [],
                           slots.near(q), [workspace.width, workspace.height])
    chi0 = np.r_[q[:2], float(out[3]), 0.0]
    tr = simulate(loop, workspace, chi0, t_final=t_final, xi=xi, beta=beta, stop_when_measured=True)
    return min(tr.measured) if tr.measured else -1


def absorbing_chain(B: np.ndarray) -> dict:
    """Fundamental matrix ``C = (I - B)^-1`` of (4.40)-(4.41), ``c = C 1`` and ``gamma = max(B 1)``."""
    B = np.asarray(B, float)
    if B.ndim != 2 or B.shape[0] != B.shape[1]:
        raise InputError("B", "must be a square matrix")
    C = np.linalg.inv(np.eye(len(B)) - B)
    gamma = float(np.max(B.sum(axis=1)))
    return {"C": C, "c": C.sum(axis=1), "gamma": gamma, "bound": 1.0 / (1.0 - gamma)}


@dataclass
class EscapeResult:
    """Outcome of one information-roadmap escape (Fig. 5.3)."""

    trapped_at: np.ndarray
    roadmap: Roadmap
    path: list
    path_states: np.ndarray  # (n, 4) states along the escape path
    final: Trajectory  # IP run after the escape path
    target: int  # target measured after escaping (-1: none)


def escape(loop: ClosedLoop, workspace: Workspace, trapped_chi, rng: np.random.Generator,
           n_milestones: int = 20, half_width: float = 12.0, t_after: float = 40.0) -> EscapeResult:
    """Escape a local minimum through the information roadmap and resume the IP controller."""
    xi, _ = goals_from(workspace, loop.robot, trapped_chi[:2])
    grid = sampling_grid(workspace, trapped_chi, half_width, xi, params=loop.params)
    roadmap = build_roadmap(workspace, trapped_chi, grid, rng, n_milestones)
    path = roadmap.escape_path()
    pieces = [np.asarray(trapped_chi, float)[None, :]]
    for a, b in zip(path[:-1], path[1:]):
        tr = roadmap.edges.get((a, b))
        pieces.append(tr.chi if tr is not None else roadmap.edges[(b, a)].chi[::-1])
    states = np.vstack(pieces)
    final = simulate(loop, workspace, states[-1], t_final=t_after, stop_when_measured=True)
    target = min(final.measured) if final.measured else -1
    return EscapeResult(np.asarray(trapped_chi), roadmap, path, states, final, target)


def escape_until_measured(loop: ClosedLoop, workspace: Workspace, trapped_chi, rng: np.random.Generator,
                          max_iterations: int = 4, **options) -> tuple[int, int, list]:
    """Repeat :func:`escape` while the robot ends trapped again: ``(target, iterations, results)``."""
    results = []
    chi = np.asarray(trapped_chi, float)
    for k in range(1, max_iterations + 1):
        res = escape(loop, workspace, chi, rng, **options)
        results.append(res)
        if res.target >= 0:
            return res.target, k, results
        chi = res.final.chi[-1]
    return -1, max_iterations, results
