"""``sensorplan verify alpha-dot``: (4.24) == AD == FD for the heading rate of the IP controller.

``alpha = atan2(-dU/dy, -dU/dx)`` (4.23 corrected). At >= 1000 random collision-free
states across random workspaces (other robots and obstacles near), the closed form
(4.24) built from the gradient and Hessian of ``U`` (numpy) is compared with the AD
directional derivative of ``alpha`` along ``[v cos theta, v sin theta]`` and with a central
difference of ``alpha`` along the same direction (Richardson-extrapolated). The relative
error is scaled by ``max(|alpha_dot|, |v| ||H|| / ||grad U||)``, the size of the two terms
of (4.24), so that cancellation to a tiny ``alpha_dot`` does not divide noise by zero.
"""
from __future__ import annotations

import numpy as np

from sensorplan.models.angles import wrap_angle

from sensorplan.solvers.potential.controller import ObstacleSlots, alpha_dot_closed_form, closed_loop
from sensorplan.studies.checks.potential import collision_free_point, random_scene
from sensorplan.studies.verify import CheckResult, register_check

TOLERANCE = 1e-7


@register_check("alpha-dot")
def check_alpha_dot(rng: np.random.Generator, n_points: int = 1000, n_scenes: int = 5) -> CheckResult:
    """Closed form (4.24) vs AD vs central differences of (4.23)."""
    max_abs = max_rel = 0.0
    n = 0
    per_scene = -(-n_points // n_scenes)
    for _ in range(n_scenes):
        ws, robot, xi, V, active, others = random_scene(rng)
        loop = closed_loop(len(ws.targets), n_others=len(others) // 2)
        slots = ObstacleSlots(ws, loop)
        size = np.array([ws.width, ws.height])
        for k in range(per_scene):
            q = collision_free_point(rng, ws, robot, others, loop.params, near_obstacle=bool(k % 2))
            chi = np.r_[q, rng.uniform(-2, 2)]
            packed = slots.near(chi)
            out = loop.derivatives(chi, xi, V, active, others, packed, size)
            g, H = np.asarray(out[1]).ravel(), np.asarray(out[2])
            xdot, ydot = chi[3] * np.cos(chi[2]), chi[3] * np.sin(chi[2])
            closed = alpha_dot_closed_form(g, H, xdot, ydot)
            ad = float(out[5])
            heading = np.r_[np.cos(chi[2]), np.sin(chi[2]), 0, 0]  # unit step, times v below
            alpha = lambda s: float(loop.derivatives(chi + s * heading, xi, V, active, others, packed, size)[3])
            central = lambda h: float(wrap_angle(alpha(h) - alpha(-h))) / (2 * h)
            fd = chi[3] * (4 * central(2.5e-5) - central(5e-5)) / 3  # Richardson, O(h^4)
            scale = max(abs(ad), abs(chi[3]) * np.linalg.norm(H, 2) / np.linalg.norm(g), 1e-12)
            err = max(abs(closed - ad), abs(fd - ad))
            max_abs = max(max_abs, err)
            max_rel = max(max_rel, err / scale)
            n += 1
    return CheckResult("alpha-dot", float(max_abs), float(max_rel), TOLERANCE, bool(max_rel <= TOLERANCE), n)
