"""Information potential (4.9)-(4.19) of the IP method, as a symbolic CasADi model.

``U(q) = U_att(q) + U_rep(q)`` (4.9) with the product of target potentials

    U_att = prod_i U_trg^i,   U_trg^i = eta1 sigma V_i^b (1 - exp(-rho_i^2 / (2 sigma V_i^b)))   (4.10)-(4.11)

the obstacle barrier ``U_obs^l = 1/2 eta2 (1/varrho_l - 1/d0)^2 U_att`` for ``varrho_l <= d0``
(4.14) and the robot-robot barrier ``U_rob^j = 1/2 eta3 (1/varrho_j - 1/d0)^2`` (4.15).

Choices (``docs/deviations.md``, Chapter 4.4):

* ``rho_i = ||xi_i - x||`` (4.21): the distance to the centre of the inscribed circle of
  the C-target slice at the goal heading (Fig. 4.5), used in both controller regimes,
  so ``U`` is smooth in ``x`` and independent of ``theta`` (as in (4.31)).
* The platform is a disc (:mod:`sensorplan.models.geometry`), so the distance to the
  C-obstacle (4.13) is ``varrho_l = dist(x, B_l) - r``; ``dist`` to a polygon is the
  minimum over its edges of the point-segment distance (clamped edge projection). It is
  C^1 off the polygon (the Hessian jumps on a set of measure zero). The walls of the
  workspace are obstacles with ``varrho = distance to the wall - r``.
* Another robot ``j`` is a disc of the same radius: ``varrho_j = ||x - x_j|| - 2 r``.
* A target that has been classified is switched off by ``active_i = 0``: its factor is
  then its saturation value ``eta1 sigma V_i^b`` (the target moved to infinity).
* ``U_att`` is divided by the product of all saturations ``eta1 sigma V_i^b``
  (``normalise=True``, a positive constant) so that it lies in [0, 1) for any number of
  targets, and the whole potential is multiplied by ``gain``; neither changes the
  directions, minima or Lyapunov arguments of 4.4.

The inputs of the CasADi functions are ``q`` (3,), ``xi`` (2M,) (goal centres, row-major),
``V`` (M,) information values, ``active`` (M,) in {0, 1}, ``others`` (2R,) positions of the
other robots.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import shapely
from shapely import Point
from shapely.ops import nearest_points

from sensorplan.models.errors import InputError
from sensorplan.models.geometry import Robot, Workspace


@dataclass(frozen=True)
class PotentialParameters:
    """Constants of (4.11)-(4.15).

    Attributes
    ----------
    eta1 : float
        Weight of the targets (4.11).
    eta2, eta3 : float
        Weights of fixed obstacles (4.14) and other robots (4.15).
    sigma, b : float
        Influence of a target: the basin of ``U_trg^i`` has width ``sqrt(sigma V_i^b)`` (m).
    d0 : float
        Obstacle distance of influence (m) (4.14)-(4.15).
    gain : float
        Positive factor multiplying the whole potential (4.9) (ours: the product (4.10)
        fixes the scale of ``U`` through ``eta1^M``, so the force scale is set separately).
    normalise : bool
        Divide ``U_att`` by the product of the saturations ``eta1 sigma V_i^b`` of all targets
        (a positive constant for given values), so ``U_att`` lies in [0, 1) whatever ``M``;
        without it the product of 27-40 factors under- or overflows the force scale.
    walls : bool
        Treat the workspace boundary as obstacles.
    """

    eta1: float = 0.02
    eta2: float = 1.0
    eta3: float = 1.0
    sigma: float = 300.0
    b: float = 1.0
    d0: float = 2.0
    gain: float = 20.0
    normalise: bool = True
    walls: bool = True

    def __post_init__(self):
        for name in ("eta1", "eta2", "eta3", "sigma", "b", "d0", "gain"):
            if not getattr(self, name) > 0:
                raise InputError(name, f"must be positive, got {getattr(self, name)}")


def segment_distance(p, a, b):
    """Distance from point ``p`` to the segment ``[a, b]`` (symbolic, clamped projection)."""
    d = b - a
    t = ca.fmin(1, ca.fmax(0, ca.dot(p - a, d) / ca.dot(d, d)))
    return ca.norm_2(p - a - t * d)


def polygon_distance(p, vertices: np.ndarray):
    """Distance from ``p`` (outside) to a polygon with ``vertices`` (n, 2): min over edges."""
    v = np.asarray(vertices, float)
    edges = [segment_distance(p, ca.DM(v[k]), ca.DM(v[(k + 1) % len(v)])) for k in range(len(v))]
    out = edges[0]
    for e in edges[1:]:
        out = ca.fmin(out, e)
    return out


def convex_polygon_distance2(p, vertices, n_vertices: int):
    """Squared distance from ``p`` to a convex polygon, zero inside (symbolic; used for ``CT'_i``).

    ``vertices`` (2 n_vertices,) are counter-clockwise ``[x1, y1, x2, y2, ...]``, padded by
    repeating a vertex (:func:`pack_convex_polygon`). Outside it is the minimum over edges of
    the squared clamped point-segment distance; inside (``p`` left of every edge) it is 0. A
    polygon of zero area (all vertices equal: a point) is never "inside", so the result is
    ``||p - v||^2``. It is C^1 (gradient ``2 (p - P(p))``, P the projection), so the
    potential (4.11), which needs only ``rho_i^2``, is C^1 and needs no square root.
    """
    verts = [vertices[2 * m:2 * m + 2] for m in range(n_vertices)]
    dist2, inside, area = None, 1, 0
    for m in range(n_vertices):
        a, b = verts[m], verts[(m + 1) % n_vertices]
        e = b - a
        length2 = ca.dot(e, e)
        t = ca.fmin(1, ca.fmax(0, ca.dot(p - a, e) / ca.fmax(length2, 1e-12)))
        dm = ca.sumsqr(p - a - t * e)
        dist2 = dm if dist2 is None else ca.fmin(dist2, dm)
        cross = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])
        inside = ca.logic_and(inside, ca.logic_or(cross >= 0, length2 <= 1e-18))
        area = area + a[0] * b[1] - b[0] * a[1]
    return ca.if_else(ca.logic_and(inside, area > 1e-12), 0, dist2)


def convex_polygon_distance(p, vertices, n_vertices: int):
    """Distance from ``p`` to a convex polygon, zero inside: ``sqrt`` of
    :func:`convex_polygon_distance2` (not differentiable at the boundary)."""
    return ca.sqrt(convex_polygon_distance2(p, vertices, n_vertices))


def pack_convex_polygon(shape, n_vertices: int) -> np.ndarray:
    """Counter-clockwise vertices (2 n_vertices,) of the convex hull of ``shape`` for
    :func:`convex_polygon_distance`, padded by repeating the last vertex.

    A hull with more than ``n_vertices`` vertices keeps a subset of them (Douglas-Peucker
    simplification of the hull), whose hull lies inside the original one. A point (or any
    shape of zero area) packs as that point repeated.
    """
    hull = shape.convex_hull
    if hull.geom_type != "Polygon" or hull.area <= 1e-12:
        v = np.asarray(hull.centroid.coords)[:1]
    else:
        tol = 1e-9
        while len(hull.exterior.coords) - 1 > n_vertices:
            hull = hull.simplify(tol).convex_hull
            tol *= 2
        v = np.asarray(shapely.orient_polygons(hull).exterior.coords)[:-1]
    out = np.repeat(v[-1:], n_vertices, axis=0)
    out[:len(v)] = v
    return out.ravel()


def _barrier(varrho, d0):
    """``1/2 (1/varrho - 1/d0)^2`` for ``varrho <= d0``, else 0 (C^1 at ``d0``)."""
    return ca.if_else(varrho <= d0, 0.5 * (1 / varrho - 1 / d0) ** 2, 0)


def obstacle_distances(x, workspace: Workspace, robot: Robot, walls: bool):
    """``varrho_l`` (4.13) for every obstacle (and the four walls): list of SX."""
    out = [polygon_distance(x, np.asarray(o.exterior.coords)[:-1]) - robot.radius for o in workspace.obstacles]
    if walls:
        out += [x[0] - robot.radius, workspace.width - x[0] - robot.radius,
                x[1] - robot.radius, workspace.height - x[1] - robot.radius]
    return out


@dataclass(frozen=True)
class InformationPotential:
    """The potential ``U`` (4.9) of one workspace and its AD derivatives.

    Attributes
    ----------
    value : casadi.Function
        ``U(q, xi, V, active, others) -> scalar``.
    derivatives : casadi.Function
        ``(q, xi, V, active, others) -> (U, grad U (3,), Hessian (3, 3))`` by CasADi AD.
    n_targets, n_others : int
    """

    value: ca.Function
    derivatives: ca.Function
    n_targets: int
    n_others: int
    workspace: Workspace
    robot: Robot
    params: PotentialParameters


def potential_expression(q, xi, V, active, others, workspace: Workspace, robot: Robot,
                         params: PotentialParameters):
    """Symbolic ``U(q)`` (4.9)-(4.15) of a workspace whose obstacles are baked in."""
    varrhos = obstacle_distances(q[:2], workspace, robot, params.walls)
    return potential_from_distances(q, xi, V, active, others, varrhos, robot, params)


def target_factor(rho2, V_i, active_i, params: PotentialParameters):
    """Factor of target ``i`` in the product (4.10): ``U_trg^i`` (4.11) at squared distance
    ``rho2``, or its saturation when the target is inactive (divided by the saturation when
    ``params.normalise``)."""
    p = params
    scale = 1 if p.normalise else p.eta1 * p.sigma * V_i ** p.b  # normalise: U_trg / saturation
    u_trg = scale * (1 - ca.exp(-rho2 / (2 * p.sigma * V_i ** p.b)))  # (4.11)
    return active_i * u_trg + (1 - active_i) * scale


def potential_from_distances(q, xi, V, active, others, varrhos, robot: Robot, params: PotentialParameters,
                             rho2=None, clearance=None, factors=None):
    """Symbolic ``U(q)`` (4.9)-(4.15) given the C-obstacle distances ``varrhos`` (4.13).

    ``rho2`` (optional, list of M expressions) replaces the squared target distances
    ``||xi_i - x||^2`` of (4.21), e.g. by the squared distance to the dilated C-target
    ``CT'_i`` (4.25) inside a cylinder; ``factors`` (optional, M expressions) gives the
    factors of (4.10) directly (:func:`target_factor`). ``clearance`` (optional, R entries) is
    an extra clearance (m) kept from each other robot:
    ``varrho_j = ||x - x_j|| - 2 r - clearance_j`` in (4.15) (0: the printed barrier).
    """
    x = q[:2]
    p = params
    M = V.numel()
    if factors is None:
        factors = [target_factor(ca.sumsqr(x - xi[2 * i:2 * i + 2]) if rho2 is None else rho2[i], V[i], active[i], p)
                   for i in range(M)]
    u_att = 1
    for f in factors:
        u_att = u_att * f  # (4.10)
    barrier = 0
    for varrho in varrhos:
        barrier = barrier + p.eta2 * _barrier(varrho, p.d0)  # (4.14)
    u_rob = 0
    for j in range(others.numel() // 2):
        varrho = ca.norm_2(x - others[2 * j:2 * j + 2]) - 2 * robot.radius
        if clearance is not None:
            varrho = varrho - clearance[j]
        u_rob = u_rob + p.eta3 * _barrier(varrho, p.d0)  # (4.15)
    return p.gain * (u_att * (1 + barrier) + u_rob)  # (4.9), (4.12)


# --- obstacle slots: a workspace-independent potential -------------------------------
# The barrier (4.14) vanishes beyond d0, so only the obstacles near the robot enter U.
# Passing the few nearest obstacles as parameters ("slots") gives one compiled function
# for every workspace, exact as long as every obstacle within d0 is in a slot.

FAR_AWAY = 1e6


def slot_distances(x, slots, n_slots: int, n_vertices: int, size, robot: Robot, walls: bool):
    """``varrho_l`` of the obstacles in ``slots`` (n_slots * n_vertices * 2,) and of the walls."""
    out = []
    for k in range(n_slots):
        base = 2 * n_vertices * k
        verts = [slots[base + 2 * m: base + 2 * m + 2] for m in range(n_vertices)]
        d = None
        for m in range(n_vertices):
            a, b = verts[m], verts[(m + 1) % n_vertices]
            e = b - a
            t = ca.fmin(1, ca.fmax(0, ca.dot(x - a, e) / ca.fmax(ca.dot(e, e), 1e-12)))
            dm = ca.norm_2(x - a - t * e)
            d = dm if d is None else ca.fmin(d, dm)
        out.append(d - robot.radius)
    if walls:
        out += [x[0] - robot.radius, size[0] - x[0] - robot.radius,
                x[1] - robot.radius, size[1] - x[1] - robot.radius]
    return out


def pack_obstacles(polygons, n_slots: int, n_vertices: int) -> np.ndarray:
    """Vertices of up to ``n_slots`` polygons padded to ``n_vertices`` each, flattened.

    Padding repeats the last vertex (a zero-length edge); empty slots hold a polygon far away.
    """
    if len(polygons) > n_slots:
        raise InputError("obstacles", f"{len(polygons)} obstacles near the robot exceed {n_slots} slots")
    out = np.full((n_slots, n_vertices, 2), FAR_AWAY)
    for k, poly in enumerate(polygons):
        v = np.asarray(poly.exterior.coords)[:-1]
        if len(v) > n_vertices:
            raise InputError("obstacles", f"obstacle with {len(v)} vertices exceeds {n_vertices}")
        out[k, :len(v)] = v
        out[k, len(v):] = v[-1]
    return out.ravel()


def information_potential(workspace: Workspace, robot: Robot | None = None,
                          params: PotentialParameters | None = None, n_others: int = 0
                          ) -> InformationPotential:
    """Build the CasADi potential of ``workspace`` for a robot sharing it with ``n_others`` robots."""
    robot = robot or Robot()
    params = params or PotentialParameters()
    M = len(workspace.targets)
    q = ca.SX.sym("q", 3)
    xi = ca.SX.sym("xi", 2 * M)
    V = ca.SX.sym("V", M)
    active = ca.SX.sym("active", M)
    others = ca.SX.sym("others", 2 * n_others)
    U = potential_expression(q, xi, V, active, others, workspace, robot, params)
    H, g = ca.hessian(U, q)
    args = [q, xi, V, active, others]
    names = ["q", "xi", "V", "active", "others"]
    value = ca.Function("U", args, [U], names, ["U"])
    derivatives = ca.Function("dU", args, [U, g, H], names, ["U", "grad", "hess"])
    return InformationPotential(value, derivatives, M, n_others, workspace, robot, params)


def closed_form_gradient(q, xi, V, active, others, workspace: Workspace, robot: Robot,
                         params: PotentialParameters, dilated=None, clearance=None) -> np.ndarray:
    """``grad U(q)`` by the closed form (4.16)-(4.19), shape (3,).

    Written independently of the CasADi model: the closest obstacle points come from
    shapely. The sign of the obstacle term is corrected: ``grad U_obs^l = -F_l v_l`` with
    ``F_l >= 0`` of (4.19) and ``v_l`` pointing away from ``CB_l`` (the print adds
    ``+F_l v_l``, which would attract the robot to the obstacle).
    ``dilated`` (optional) maps a target index ``i`` to the polygon ``CT'_i`` (4.25): its
    ``rho_i`` is then the distance to that polygon (0 inside) and ``rho_i n_i = x - P_i(x)``
    with ``P_i(x)`` the closest point of ``CT'_i`` (shapely). ``clearance`` (optional, one
    entry per other robot) is the extra clearance of (4.15) (see :func:`potential_from_distances`).
    """
    p = params
    x = np.asarray(q, float)[:2]
    xi = np.asarray(xi, float).reshape(-1, 2)
    V = np.asarray(V, float)
    active = np.asarray(active, float)
    s = p.sigma * V ** p.b
    diff = x - xi
    for i, polygon in (dilated or {}).items():
        inside = polygon.covers(Point(x))
        diff[i] = 0.0 if inside else x - np.asarray(nearest_points(polygon, Point(x))[0].coords[0])
    rho = np.linalg.norm(diff, axis=1)
    expo = np.exp(-rho ** 2 / (2 * s))
    u_trg = active * p.eta1 * s * (1 - expo) + (1 - active) * p.eta1 * s
    # obstacles within d0: varrho_l and v_l (pointing away from CB_l)
    near = []
    for obstacle in workspace.obstacles:
        c = np.asarray(nearest_points(obstacle, Point(x))[0].coords[0])
        dist = np.linalg.norm(x - c)
        near.append((dist - robot.radius, (x - c) / dist))
    if p.walls:
        r = robot.radius
        near += [(x[0] - r, np.array([1.0, 0.0])), (workspace.width - x[0] - r, np.array([-1.0, 0.0])),
                 (x[1] - r, np.array([0.0, 1.0])), (workspace.height - x[1] - r, np.array([0.0, -1.0]))]
    near = [(d, v) for d, v in near if d <= p.d0]
    u_att = float(np.prod(u_trg))
    barrier_sum = sum((1 / d - 1 / p.d0) ** 2 for d, _ in near)
    grad = np.zeros(2)
    for i in range(len(V)):
        others_prod = float(np.prod(np.delete(u_trg, i)))
        N_i = active[i] * others_prod * p.eta1 * rho[i] * expo[i]  # (4.18)
        A_i = 0.5 * p.eta2 * barrier_sum * N_i  # (4.17)
        if rho[i] > 0:
            grad += (N_i + A_i) * diff[i] / rho[i]  # n_i = grad rho_i
    for d, v in near:
        F_l = p.eta2 * (1 / d - 1 / p.d0) * u_att / d ** 2  # (4.19)
        grad -= F_l * v
    if p.normalise:  # U_att divided by the product of the saturations (a positive constant)
        grad /= float(np.prod(p.eta1 * s))
    others = np.asarray(others, float).reshape(-1, 2)
    extra = np.zeros(len(others)) if clearance is None else np.asarray(clearance, float)
    for xj, c in zip(others, extra):
        dist = np.linalg.norm(x - xj)
        d = dist - 2 * robot.radius - c
        if d <= p.d0:
            grad -= p.eta3 * (1 / d - 1 / p.d0) * (x - xj) / dist / d ** 2  # (4.16), last term
    return p.gain * np.array([grad[0], grad[1], 0.0])


def classical_potential(q, xi, active, others, varrhos, robot: Robot, params: PotentialParameters,
                        zeta: float = 0.05, d_star: float = 10.0, clearance=None):
    """Classical potential field (the PF baseline of 5.1), symbolic.

    Superposition of the attractions of every active goal centre (quadratic within
    ``d_star``, conic beyond; Khatib 1986, Latombe 1991), additive repulsion
    ``1/2 eta2 (1/varrho - 1/d0)^2`` of every obstacle within ``d0`` and (4.15) of the other
    robots (with the optional extra ``clearance`` per robot); information values are ignored.
    Scaled by ``params.gain`` like (4.9).
    """
    x = q[:2]
    p = params
    u_att = 0
    for i in range(xi.numel() // 2):
        rho = ca.norm_2(x - xi[2 * i:2 * i + 2])
        well = ca.if_else(rho <= d_star, 0.5 * zeta * rho ** 2, d_star * zeta * rho - 0.5 * zeta * d_star ** 2)
        u_att = u_att + active[i] * well
    u_rep = 0
    for varrho in varrhos:
        u_rep = u_rep + p.eta2 * _barrier(varrho, p.d0)
    for j in range(others.numel() // 2):
        varrho = ca.norm_2(x - others[2 * j:2 * j + 2]) - 2 * robot.radius
        if clearance is not None:
            varrho = varrho - clearance[j]
        u_rep = u_rep + p.eta3 * _barrier(varrho, p.d0)
    return p.gain * (u_att + u_rep)
