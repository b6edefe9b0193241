"""Reference OCP: minimum-time motion of the second-order unicycle (2.4).

The robot drives from a start pose at rest to a goal pose at rest in minimum
time under the bounds of section 5.1 (``|a| <= 5``, ``|v| <= 2``,
``|w| <= pi/10``), keeping a clearance from polygonal obstacles:

    minimise    T
    subject to  xdot = f(x, u)                       (2.4), RK4 per interval
                x(0) = [start, 0],  v(T) = 0,  position(T) = goal position,
                sin(theta(T) - theta_goal) = 0,  cos(theta(T) - theta_goal) >= 0
                |a| <= a_max, |v| <= v_max, |w| <= w_max
                d_j(x(s), y(s)) >= clearance + v_max h / 2
                        every obstacle piece j, every checked time s = t_k + i h,
                        h = T / (N S), i = 0 .. S-1 (the nodes and the RK4 substep states)

The goal heading is imposed modulo 2 pi (sine and cosine of the heading error)
so that ``theta = pi`` and ``theta = -pi`` are the same goal.

Obstacles are shapely polygons. Each is split into convex pieces
(constrained Delaunay triangles, or the polygon itself when convex). For a
convex piece with unit outward edge normals ``n_i`` and offsets ``b_i`` the
point ``p`` is outside with clearance ``c`` if ``max_i (n_i . p - b_i) >= c``
(each term is the signed distance to an edge line, and their maximum is a lower
bound of the Euclidean distance to the piece). The max is smoothed by a
log-sum-exp of sharpness ``k`` (1/m), tightened by ``log(m)/k`` so the smooth
constraint implies the exact one:

    (1/k) log sum_i exp(k (n_i . p - b_i)) >= c + log(m) / k.

The keep-out is checked at every RK4 substep state, not only at the nodes: the
checked points are ``h = T / (N S)`` seconds apart (``S`` substeps per
interval), and the margin ``v_max h / 2`` certifies the path between them.
Guarantee: ``g(p) = max_i (n_i . p - b_i)`` is 1-Lipschitz and a lower bound of
the distance to the piece; the control is constant on an interval, so the speed
``|v|`` is linear in time there and ``|v| <= v_max`` at the nodes bounds it on
the whole path; every time lies within ``h / 2`` of a checked time, so the
robot is within ``v_max h / 2`` of a checked point ``q`` and

    dist(p(t)) >= g(p(t)) >= g(q) - v_max h / 2 >= clearance.

The continuous path therefore never comes closer than ``clearance`` to an
obstacle (up to the RK4 error of the checked states, O(h^4)). The margin grows
with ``T / N``: a narrow passage that needs it smaller needs more intervals.
A goal that cannot be reached (walled in) is infeasible and raises
:class:`SolverError` instead of a path that hops a wall between nodes.
"""
from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from sensorplan.models import unicycle
from sensorplan.models.angles import wrap_angle
from sensorplan.models.integrators import rk4
from sensorplan.models.errors import InputError, SolverError
from sensorplan.models.validation import as_array, as_float, positive_int
from sensorplan.ocp.problem import OCP, FreeTime
from sensorplan.ocp.solution import Solution

#: Default number of control intervals.
N_DEFAULT = 40
#: Default RK4 substeps per interval.
SUBSTEPS = 2
#: Default sharpness of the log-sum-exp keep-out (1/m).
SHARPNESS = 20.0


def convex_pieces(polygon: Polygon) -> list[Polygon]:
    """The polygon itself when convex, else its constrained Delaunay triangles."""
    if not isinstance(polygon, Polygon) or polygon.is_empty or not polygon.is_valid:
        raise InputError("obstacle", f"expected a valid shapely Polygon, got {polygon!r}")
    if polygon.interiors:
        raise InputError("obstacle", "polygons with holes are not supported")
    if polygon.equals(polygon.convex_hull):
        return [orient(polygon.simplify(0.0), sign=1.0)]
    triangles = shapely.constrained_delaunay_triangles(polygon)
    return [orient(t, sign=1.0) for t in triangles.geoms if t.area > 1e-12]


def half_planes(piece: Polygon) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals ``n`` (m, 2) and offsets ``b`` (m,) with ``piece = {p : n p <= b}``."""
    corners = np.asarray(piece.exterior.coords)[:-1]
    edges = np.roll(corners, -1, axis=0) - corners
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])  # outward for counter-clockwise corners
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 1e-12
    normals = normals[keep] / lengths[keep, None]
    return normals, np.einsum("ij,ij->i", normals, corners[keep])


def keep_out(position, piece: Polygon, sharpness: float = SHARPNESS):
    """Smooth lower bound of the distance from ``position`` (2x1 SX) to a convex piece (m).

    Returns the log-sum-exp of the signed edge distances minus ``log(m)/k``:
    a smooth function that is at most the exact ``max_i (n_i . p - b_i)``.
    """
    normals, offsets = half_planes(piece)
    distances = ca.mtimes(ca.DM(normals), position) - ca.DM(offsets)
    return ca.logsumexp(sharpness * distances) / sharpness - math.log(len(offsets)) / sharpness


def exact_clearance(points: np.ndarray, obstacles) -> np.ndarray:
    """Euclidean distance of each point (M, 2) to the nearest obstacle (0 inside), by shapely."""
    if not obstacles:
        return np.full(len(points), np.inf)
    union = shapely.union_all(list(obstacles))
    return np.array([union.distance(shapely.Point(p)) for p in points])


def node_spacing(sol: Solution, bounds: unicycle.Bounds = unicycle.Bounds()) -> float:
    """Largest distance the robot can travel between two nodes, ``v_max T / N`` (m)."""
    return bounds.v_max * sol.T / (len(sol.t) - 1)


def substep_states(x, u, h, substeps: int) -> list:
    """States ``x(t_k + i h)``, ``i = 0 .. substeps - 1``, of one interval under the constant control ``u``.

    The same RK4 substeps as the transcription's integrator (``set_ode(...,
    substeps=substeps)``), written out so that a path constraint can see them.
    """
    states = [x]
    for _ in range(substeps - 1):
        states.append(rk4(lambda xi, _t: (unicycle.ode_rhs(xi, u), 0), states[-1], h, 1)[0])
    return states


def _build(N, bounds, obstacles_wkb, clearance, sharpness, substeps, between: bool = True) -> OCP:
    """The minimum-time OCP; ``start`` and ``goal`` are its parameters (one build, many solves).

    ``between=False`` checks the keep-out at the nodes only, without margin (a warm-start stage)."""
    ocp = OCP(N=N, T=FreeTime(guess=10.0, lb=1e-2, ub=1e4))
    x = ocp.state("x", unicycle.NX)
    u = ocp.control("u", unicycle.NU)
    start = ocp.parameter("start", 3)
    goal = ocp.parameter("goal", 3)
    ocp.set_ode(unicycle.ode_rhs(x, u), integrator="rk4", substeps=substeps)
    ocp.minimize_time()
    ocp.set_bounds(u, [-bounds.a_max, -bounds.w_max], [bounds.a_max, bounds.w_max])
    ocp.set_bounds(x[3], -bounds.v_max, bounds.v_max)
    ocp.subject_to_initial(x[:3] == start)
    ocp.subject_to_initial(x[3] == 0)
    ocp.subject_to_final(x[:2] == goal[:2])
    ocp.subject_to_final(x[3] == 0)
    ocp.subject_to_final(ca.sin(x[2] - goal[2]) == 0)
    ocp.subject_to_final(ca.cos(x[2] - goal[2]) >= 0)
    h = ocp.T / (N * substeps)  # time between checked points (s)
    margin = bounds.v_max * h / 2  # the farthest the robot gets from the nearest checked point (m)
    checked = substep_states(x, u, h, substeps)
    if not between:
        margin, checked = 0.0, checked[:1]
    for wkb in obstacles_wkb:
        for piece in convex_pieces(shapely.from_wkb(wkb)):
            for state in checked:  # the node itself depends on x only: it is also checked at t0 + T
                ocp.subject_to(keep_out(state[:2], piece, sharpness) - margin >= clearance)
    return ocp


_cached_build = lru_cache(maxsize=16)(_build)


def polyline_guess(waypoints, start_heading: float, goal_heading: float, N: int,
                   bounds: unicycle.Bounds = unicycle.Bounds()) -> dict:
    """Initial guess along a polyline of positions (M, 2), from rest to rest.

    Nodes are spaced evenly by arc length; the heading follows the segments,
    unwrapped so that it starts at ``start_heading`` and ends at the copy of
    ``goal_heading`` nearest to the last segment's direction (the goal-heading
    constraint then holds at the guess, away from its degenerate antipode);
    ``T`` allows a cruise at 3/4 of ``v_max`` plus the turns at ``w_max``.
    """
    points = np.asarray(waypoints, float)
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    length = float(arc[-1])
    s = np.linspace(0.0, length, N + 1)
    position = np.column_stack([np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])])
    if length > 1e-9:
        segment = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(lengths) - 1)
        direction = points[segment + 1] - points[segment]
        along = np.arctan2(direction[:, 1], direction[:, 0])
    else:
        along = np.full(N + 1, start_heading)
    heading = np.unwrap(np.concatenate([[start_heading], along[1:-1]]))
    last = heading[-1] if N > 1 else start_heading
    end = last + wrap_angle(goal_heading - last)
    heading = np.concatenate([heading, [end]])
    turn = float(np.sum(np.abs(np.diff(heading))))
    T = max(length / (0.75 * bounds.v_max) + turn / bounds.w_max, 1.0)
    dt = T / N
    speed = np.full(N + 1, min(length / T, bounds.v_max))
    speed[[0, -1]] = 0.0
    controls = np.column_stack([np.clip(np.diff(speed) / dt, -bounds.a_max, bounds.a_max),
                                np.clip(np.diff(heading) / dt, -bounds.w_max, bounds.w_max)])
    return {"x": np.column_stack([position, heading, speed]), "u": controls, "T": T}


def straight_line_guess(start, goal, N: int, bounds: unicycle.Bounds = unicycle.Bounds()) -> dict:
    """:func:`polyline_guess` along the segment start -> goal."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    return polyline_guess([start[:2], goal[:2]], start[2], goal[2], N, bounds)


def detour_guesses(start, goal, obstacles, N: int, clearance: float = 0.0,
                   bounds: unicycle.Bounds = unicycle.Bounds()) -> list[dict]:
    """Guesses through a waypoint to the left and to the right of the segment start -> goal.

    The waypoint sits on the perpendicular bisector, as far out as the largest
    obstacle's circumradius plus the clearance plus 1 m.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    delta = goal[:2] - start[:2]
    length = float(np.hypot(*delta))
    normal = np.array([-delta[1], delta[0]]) / length if length > 1e-9 else np.array([0.0, 1.0])
    radius = max((shapely.minimum_bounding_radius(o) for o in obstacles), default=0.0)
    offset = radius + clearance + 1.0
    middle = 0.5 * (start[:2] + goal[:2])
    return [polyline_guess([start[:2], middle + side * offset * normal, goal[:2]], start[2], goal[2], N, bounds)
            for side in (1.0, -1.0)]


def solve_min_time(start, goal, bounds: unicycle.Bounds = unicycle.Bounds(), obstacles=(), N: int = N_DEFAULT,
                   clearance: float = 0.0, guess=None, solver: str = "ipopt", options: dict | None = None,
                   strict: bool = True) -> Solution:
    """Minimum-time path of the second-order unicycle from ``start`` to ``goal``.

    Parameters
    ----------
    start, goal : array (3,)
        Poses ``[x, y, theta]`` (m, m, rad); the robot is at rest at both.
    bounds : unicycle.Bounds
        ``a_max`` (m/s^2), ``v_max`` (m/s), ``w_max`` (rad/s); section 5.1 by default.
    obstacles : sequence of shapely Polygon
        Keep-out regions.
    N : int
        Control intervals.
    clearance : float
        Required distance from every obstacle along the whole path (m), e.g. the robot
        radius; certified by checking the RK4 substep states with the margin
        ``v_max T / (2 N S)`` (see the module docstring).
    guess : dict | Solution | None
        Initial guess. By default the straight line (:func:`straight_line_guess`)
        and, with obstacles or when it fails, detours on either side
        (:func:`detour_guesses`) are tried, and the fastest converged solution
        is returned. With obstacles, each guess is first refined on the
        problem with the keep-out at the nodes only (no margin), whose
        solution then starts the certified problem.
    strict : bool
        Raise :class:`SolverError` on failure (default) or return the failed solution.

    Returns
    -------
    Solution
        ``sol.T`` is the minimum time (s); ``sol.x`` (N+1, 4), ``sol.u`` (N, 2).
    """
    start = as_array("start", start, shape=(3,))
    goal = as_array("goal", goal, shape=(3,))
    # one cached build per structure (N, bounds, obstacles) serves every start and goal
    structure = (positive_int("N", N), bounds, tuple(shapely.to_wkb(o) for o in _obstacles(obstacles)),
                 _clearance(clearance), SHARPNESS, SUBSTEPS)
    ocp = _cached_build(*structure)
    params = {"start": start, "goal": goal}
    if guess is not None:
        return ocp.solve(params=params, guess=guess, solver=solver, options=options, strict=strict)
    # the NLP is nonconvex: try the straight line, then a detour on either side; keep the fastest success
    polygons = _obstacles(obstacles)
    guesses = [straight_line_guess(start, goal, ocp.N, bounds)]
    guesses += detour_guesses(start, goal, polygons, ocp.N, clearance, bounds)
    best = None
    # with obstacles each guess is first relaxed to the keep-out at the nodes only (a homotopy step:
    # the certified problem started from a raw polyline tends to stall in poor local minima)
    nodes_only = _cached_build(*structure, between=False) if polygons else None
    for index, candidate in enumerate(guesses):
        if nodes_only is not None:
            relaxed = nodes_only.solve(params=params, guess=candidate, solver=solver, options=options, strict=False)
            if relaxed.success:
                candidate = {"x": relaxed.x, "u": relaxed.u, "T": relaxed.T}
        sol = ocp.solve(params=params, guess=candidate, solver=solver, options=options, strict=False)
        if sol.success and (best is None or sol.T < best.T):
            best = sol
        if best is not None and not polygons:
            break  # without obstacles the straight line is the homotopy class that matters
        if best is None and index == len(guesses) - 1:
            best = sol
    if strict and not best.success:
        raise SolverError(solver, best.status, "minimum-time unicycle: no initial guess converged")
    return best


def _obstacles(obstacles) -> list[Polygon]:
    result = []
    for index, obstacle in enumerate(obstacles):
        if not isinstance(obstacle, Polygon):
            try:
                obstacle = Polygon(obstacle)
            except (TypeError, ValueError, AttributeError):
                raise InputError(f"obstacles[{index}]", "expected a shapely Polygon or a list of corners") from None
        if obstacle.is_empty or not obstacle.is_valid or obstacle.area <= 0:
            raise InputError(f"obstacles[{index}]", "expected a valid polygon with positive area")
        result.append(obstacle)
    return result


def _clearance(value) -> float:
    value = as_float("clearance", value)
    if not math.isfinite(value) or value < 0:
        raise InputError("clearance", f"expected a non-negative distance, got {value}")
    return value
