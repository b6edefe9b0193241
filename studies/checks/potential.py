"""``sensorplan verify potential-gradient``: closed form (4.16)-(4.19) == AD == FD.

At >= 1000 random collision-free configurations across random workspaces (with
other robots nearby and about half of the points inside an obstacle's distance of
influence ``d0``), the closed-form gradient of the information potential is compared
with CasADi AD, and AD with central finite differences of ``U``. The relative error of
a point is normwise: ``||a - b||_inf / ||b||_inf``.
"""
from __future__ import annotations

import numpy as np
from shapely import Point

from sensorplan.models import geometry as geo
from sensorplan.models.potential import (PotentialParameters, closed_form_gradient,
                                         information_potential)
from sensorplan.studies.verify import CheckResult, central_difference, register_check

TOLERANCE = 1e-7


def random_scene(rng, n_targets=6, n_obstacles=5, n_others=2, size=30.0):
    """A random workspace, goal centres, values, active flags and other robots."""
    robot = geo.Robot()
    ws = geo.random_workspace(rng, n_targets, n_obstacles, width=size, height=size)
    x_from = geo.free_configuration(rng, ws, robot)[:2]
    xi = np.concatenate([geo.target_goal(t, robot, x_from).xi for t in ws.targets])
    active = (rng.uniform(size=n_targets) < 0.8).astype(float)
    others = np.concatenate([geo.free_configuration(rng, ws, robot)[:2] for _ in range(n_others)])
    return ws, robot, xi, ws.values, active, others


def collision_free_point(rng, ws, robot, others, params, near_obstacle: bool, margin=0.05):
    """A configuration with every ``varrho > margin``; optionally within ``d0`` of an obstacle."""
    for _ in range(10000):
        if near_obstacle and ws.obstacles:
            box = ws.obstacles[rng.integers(len(ws.obstacles))].buffer(robot.radius + params.d0).bounds
            x = rng.uniform(box[:2], box[2:])
        else:
            x = rng.uniform(0, [ws.width, ws.height])
        r = robot.radius + margin
        if not (r < x[0] < ws.width - r and r < x[1] < ws.height - r):
            continue
        if any(o.distance(Point(x)) <= r for o in ws.obstacles):
            continue
        if any(np.linalg.norm(x - xj) <= 2 * robot.radius + margin for xj in others.reshape(-1, 2)):
            continue
        return np.r_[x, rng.uniform(-np.pi, np.pi)]
    raise RuntimeError("no collision-free point")


def richardson_difference(f, x, step=1e-5):
    """Central differences at ``step`` and ``step/2`` combined by Richardson extrapolation (O(h^4)).

    Plain central differences leave an O(h^2) truncation error that the stiff
    obstacle barrier (curvature ~ 1/varrho^4) lifts above 1e-7.
    """
    coarse = central_difference(f, x, step=step)
    fine = central_difference(f, x, step=step / 2)
    return ((4 * fine - coarse) / 3).ravel()


def gradient_triples(rng, n_points=1000, n_scenes=5):
    """Yield (closed form, AD, FD) gradients at ``n_points`` points over ``n_scenes`` scenes."""
    params = PotentialParameters()
    per_scene = -(-n_points // n_scenes)
    for _ in range(n_scenes):
        ws, robot, xi, V, active, others = random_scene(rng)
        model = information_potential(ws, robot, params, n_others=len(others) // 2)
        for k in range(per_scene):
            q = collision_free_point(rng, ws, robot, others, params, near_obstacle=bool(k % 2))
            _, g_ad, _ = model.derivatives(q, xi, V, active, others)
            g_ad = np.asarray(g_ad).ravel()
            g_cf = closed_form_gradient(q, xi, V, active, others, ws, robot, params)
            g_fd = richardson_difference(lambda z: float(model.value(z, xi, V, active, others)), q)
            yield g_cf, g_ad, g_fd


def normwise(pairs, name, tolerance):
    max_abs = max_rel = 0.0
    n = 0
    for a, b in pairs:
        scale = max(np.max(np.abs(b)), 1e-300)
        err = float(np.max(np.abs(a - b)))
        if not np.isfinite(err):
            return CheckResult(name, float("inf"), float("inf"), tolerance, False, n + 1)
        max_abs = max(max_abs, err)
        max_rel = max(max_rel, err / scale)
        n += 1
    return CheckResult(name, float(max_abs), float(max_rel), tolerance, bool(max_rel <= tolerance), n)


def closed_form_ad_fd_check(name, triples) -> CheckResult:
    """Closed form vs AD and FD vs AD over ``(g_cf, g_ad, g_fd)`` triples; points counted once."""
    pairs = []
    for g_cf, g_ad, g_fd in triples:
        pairs.append((g_cf, g_ad))
        pairs.append((g_fd, g_ad))
    result = normwise(pairs, name, TOLERANCE)
    return CheckResult(result.name, result.max_abs_err, result.max_rel_err, result.tolerance,
                       result.passed, result.n_points // 2)


@register_check("potential-gradient")
def check_potential_gradient(rng: np.random.Generator, n_points: int = 1000) -> CheckResult:
    """Closed form (4.16)-(4.19) vs AD, and AD vs central differences, normwise relative."""
    return closed_form_ad_fd_check("potential-gradient", gradient_triples(rng, n_points))
