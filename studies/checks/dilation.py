"""``sensorplan verify potential-gradient-dilated``: the near-mode potential of (4.25)-(4.27).

Inside a goal cylinder the switched controller (4.27) measures the distance to one target
with respect to its dilated C-target ``CT'_i`` (4.25)-(4.26) (zero inside it), and the
robot-robot barrier (4.15) may carry an extra clearance (the right-of-way rule of the
team simulation). At >= 1000 random collision-free configurations across random
workspaces (a third of them inside ``CT'_i``, a third within 1 m of it) the closed form
(4.16)-(4.19), with ``rho_i n_i = x - P_i(x)`` from shapely's closest point of ``CT'_i``, is
compared with CasADi AD of the symbolic model, and AD with Richardson central differences.
Points within 1e-4 m of the boundary of ``CT'_i`` (where the Hessian jumps) are not used.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import shapely
from shapely import Point

from sensorplan.models import geometry as geo
from sensorplan.models.potential import (PotentialParameters, closed_form_gradient, convex_polygon_distance2,
                                         obstacle_distances, pack_convex_polygon, potential_from_distances)
from sensorplan.studies.checks.potential import (closed_form_ad_fd_check, collision_free_point, random_scene,
                                                 richardson_difference)
from sensorplan.studies.verify import CheckResult, register_check

N_DILATED = 12


def dilated_scene(rng):
    """A random scene, one active target ``i`` with its packed ``CT'_i`` and random clearances."""
    ws, robot, xi, V, active, others = random_scene(rng)
    i = int(rng.integers(len(ws.targets)))
    active[i] = 1.0
    x_from = geo.free_configuration(rng, ws, robot)[:2]
    goal = geo.target_goal(ws.targets[i], robot, x_from)
    xi = xi.copy()
    xi[2 * i:2 * i + 2] = goal.xi
    margin = rng.uniform(0.1, 0.9) * goal.radius
    packed = pack_convex_polygon(geo.dilated_c_target(goal, margin), N_DILATED)
    clearance = rng.uniform(0.0, 1.0, len(others) // 2)
    return ws, robot, xi, V, active, others, i, packed, clearance


def near_mode_potential(ws, robot, params, xi, V, active, others, i, packed, clearance) -> ca.Function:
    """``U'(q)`` with ``rho_i`` the distance to the packed ``CT'_i`` (symbolic, parameters fixed)."""
    q = ca.SX.sym("q", 3)
    x = q[:2]
    xi_dm = ca.DM(xi)
    d2_ct = convex_polygon_distance2(x, ca.DM(packed), N_DILATED)
    rho2 = [d2_ct if k == i else ca.sumsqr(x - xi_dm[2 * k:2 * k + 2]) for k in range(len(V))]
    varrhos = obstacle_distances(x, ws, robot, params.walls)
    U = potential_from_distances(q, xi_dm, ca.DM(V), ca.DM(active), ca.DM(others), varrhos, robot, params,
                                 rho2=rho2, clearance=ca.DM(clearance))
    return ca.Function("U_near", [q], [U, ca.gradient(U, q)])


def _point(rng, ws, robot, others, clearance, params, polygon, kind: int):
    """A collision-free configuration: inside ``CT'_i`` (0), within 1 m of it (1) or anywhere (2)."""
    region = polygon if kind == 0 else polygon.buffer(1.0)
    for _ in range(2000):
        if kind == 2:
            q = collision_free_point(rng, ws, robot, others, params, near_obstacle=bool(rng.integers(2)))
        else:
            lo, hi = np.asarray(region.bounds[:2]), np.asarray(region.bounds[2:])
            q = np.r_[rng.uniform(lo, hi), rng.uniform(-np.pi, np.pi)]
            if not region.contains(Point(q[:2])):
                continue
            r = robot.radius + 0.05
            if not (r < q[0] < ws.width - r and r < q[1] < ws.height - r):
                continue
            if any(o.distance(Point(q[:2])) <= r for o in ws.obstacles):
                continue
        gaps = np.linalg.norm(others.reshape(-1, 2) - q[:2], axis=1) - 2 * robot.radius - clearance
        if np.all(gaps > 0.05) and polygon.exterior.distance(Point(q[:2])) > 1e-4:
            return q
    return None


def gradient_triples(rng, n_points=1000, n_scenes=8):
    """Yield (closed form, AD, FD) gradients of the near-mode potential."""
    params = PotentialParameters()
    per_scene = -(-n_points // n_scenes)
    made = 0
    while made < n_points:
        ws, robot, xi, V, active, others, i, packed, clearance = dilated_scene(rng)
        polygon = shapely.MultiPoint(packed.reshape(-1, 2)).convex_hull
        f = near_mode_potential(ws, robot, params, xi, V, active, others, i, packed, clearance)
        for k in range(per_scene):
            q = _point(rng, ws, robot, others, clearance, params, polygon, k % 3)
            if q is None:
                continue
            g_ad = np.asarray(f(q)[1]).ravel()
            g_cf = closed_form_gradient(q, xi, V, active, others, ws, robot, params, dilated={i: polygon},
                                        clearance=clearance)
            g_fd = richardson_difference(lambda z: float(f(z)[0]), q)
            made += 1
            yield g_cf, g_ad, g_fd


@register_check("potential-gradient-dilated")
def check_dilated_potential_gradient(rng: np.random.Generator, n_points: int = 1000) -> CheckResult:
    """Near-mode potential with ``CT'_i`` (4.25): closed form vs AD, AD vs FD, normwise relative."""
    return closed_form_ad_fd_check("potential-gradient-dilated", gradient_triples(rng, n_points))
