"""Rapidly exploring information random trees (RRIT), the RRT baseline of 5.1 (4.5)-(4.7).

Online, one robot: at every replanning the robot samples ``n_samples`` milestones around
itself. Directions follow the normal mixture (4.5) centred on the bearings of its assigned,
unclassified targets (weights proportional to their information values ``V_j``, standard
deviation ``sigma1``); magnitudes are uniform on ``step_range`` m. Milestones are ordered by
importance: exploration (4.6) ``R = rho`` when no assigned target is within
``exploit_radius``, exploitation (4.7)
``R = k2 exp(-1 / (2 f rho^2)) + k1 sum_j exp(-rho_j^2 / (2 e V_j^2))`` otherwise. The first
feasible milestone (its straight segment keeps the disc robot clear of obstacles and inside
the workspace) becomes the goal, reached with the switched controller as local planner
(single goal at the milestone). Targets whose C-target the robot crosses on the way are
measured. Only the subtree towards the chosen milestone is kept, so the tree is the path.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely import LineString

from sensorplan.models.geometry import Workspace
from sensorplan.solvers.potential.baselines.waypoint_legs import WaypointRobot


@dataclass(frozen=True)
class RRITParameters:
    n_samples: int = 15
    step_range: tuple = (2.0, 8.0)
    sigma1: float = 0.5
    k1: float = 2.0
    k2: float = 1.0
    f: float = 0.05
    e: float = 25.0
    exploit_radius: float = 15.0
    leg_time: float = 10.0


def importance(candidates: np.ndarray, x, targets_xy: np.ndarray, values: np.ndarray, exploit: bool,
               p: RRITParameters) -> np.ndarray:
    """(4.6) in exploration, (4.7) in exploitation, for candidate positions (n, 2)."""
    rho = np.linalg.norm(candidates - np.asarray(x)[:2], axis=1)
    if not exploit:
        return rho  # (4.6)
    rho_j = np.linalg.norm(candidates[:, None, :] - targets_xy[None, :, :], axis=2)
    return p.k2 * np.exp(-1.0 / (2 * p.f * np.maximum(rho, 1e-9) ** 2)) + \
        p.k1 * np.sum(np.exp(-rho_j ** 2 / (2 * p.e * values[None, :] ** 2)), axis=1)  # (4.7)


def run_rrit(workspace: Workspace, chi0, assigned, horizon: float, rng: np.random.Generator,
             params: RRITParameters = RRITParameters(), dt: float = 0.05) -> tuple[dict, np.ndarray]:
    """Drive one robot with RRIT for ``horizon`` s: ``(measured {target: time}, states (n, 4))``."""
    robot = WaypointRobot(workspace, chi0, assigned, dt)
    r = robot.planner.robot.radius
    centres = np.array([t.centroid.coords[0] for t in workspace.targets])
    while robot.t < horizon - dt and robot.unclassified.any():
        chi = robot.chi
        act = np.flatnonzero(robot.unclassified > 0.5)
        bearings = np.arctan2(centres[act, 1] - chi[1], centres[act, 0] - chi[0])
        w = workspace.values[act] / workspace.values[act].sum()
        comp = rng.choice(len(act), size=params.n_samples, p=w)
        directions = rng.normal(bearings[comp], params.sigma1)  # (4.5)
        lengths = rng.uniform(*params.step_range, params.n_samples)
        cand = chi[:2] + lengths[:, None] * np.column_stack([np.cos(directions), np.sin(directions)])
        exploit = bool(np.min(np.linalg.norm(centres[act] - chi[:2], axis=1)) <= params.exploit_radius)
        order = np.argsort(-importance(cand, chi, centres[act], workspace.values[act], exploit, params))
        goal = None
        for k in order:
            q = cand[k]
            if not (r < q[0] < workspace.width - r and r < q[1] < workspace.height - r):
                continue
            swept = LineString([chi[:2], q]).buffer(r + 0.1)
            if any(swept.intersects(o) for o in workspace.obstacles):
                continue
            goal = np.r_[q, directions[k]]
            break
        if goal is None:
            break  # no feasible milestone: the tree cannot grow
        robot.drive(goal[:2], float(goal[2]), min(params.leg_time, horizon - robot.t))
    return robot.result()
