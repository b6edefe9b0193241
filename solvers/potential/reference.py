"""The IP controller against the reference optimal control problem (study ``ip-ocp-ratio``).

For a start at rest and one target, the reference is the minimum-time multiple-shooting
path of the second-order unicycle (:func:`sensorplan.ocp.unicycle.solve_min_time`, bounds
of 5.1, obstacles as constraints with the robot radius as clearance) from the start to the
goal configuration of the switched controller: position ``xi_i`` (the inscribed-circle
centre of the C-target slice) with heading ``beta_i`` (4.20), at rest. The IP time is the
first time the closed loop is within ``epsilon`` of ``xi_i`` in the near mode with
``|theta - beta_i| <= heading_tol`` (its goal reached up to the switching tolerance); the
ratios IP/OCP of time and path length are reported. The OCP is solved from two initial
guesses (straight line, and the IP trajectory) and the better local optimum is kept.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorplan.models.angles import wrap_angle
from sensorplan.models.errors import SolverError
from sensorplan.models.geometry import Workspace
from sensorplan.ocp.unicycle import solve_min_time
from sensorplan.solvers.potential.controller import ClosedLoop, goals_from, simulate
@dataclass(frozen=True)
class Comparison:
    ip_time: float
    ocp_time: float
    ip_length: float
    ocp_length: float

    @property
    def time_ratio(self) -> float:
        return self.ip_time / self.ocp_time

    @property
    def length_ratio(self) -> float:
        return self.ip_length / self.ocp_length


def compare_with_ocp(loop: ClosedLoop, workspace: Workspace, chi0, t_final: float = 60.0,
                     heading_tol: float = 0.05, N: int = 40) -> Comparison:
    """IP time and path length to the goal pose vs the minimum-time OCP (single target)."""
    xi, beta = goals_from(workspace, loop.robot, chi0[:2])
    tr = simulate(loop, workspace, chi0, t_final=t_final, xi=xi, beta=beta, measure=False)
    err = np.abs(wrap_angle(beta[0] - tr.chi[:, 2]))
    done = np.flatnonzero((tr.mode > 0) & (err <= heading_tol))
    if done.size == 0:
        raise SolverError("ip_controller", "goal_not_reached", f"not at the goal pose within {t_final} s")
    k = int(done[0])
    goal = np.r_[xi[:2], beta[0]]
    options = dict(obstacles=workspace.obstacles, clearance=loop.robot.radius if workspace.obstacles else 0.0, N=N)
    # two starts (IPOPT finds local optima): the straight line, and the IP trajectory itself
    s = np.linspace(0.0, tr.t[k], N + 1)
    x_guess = np.column_stack([np.interp(s, tr.t[:k + 1], tr.chi[:k + 1, j]) for j in range(4)])
    x_guess[-1] = np.r_[goal[:2], tr.chi[k, 2] + wrap_angle(goal[2] - tr.chi[k, 2]), 0.0]
    u_guess = np.column_stack([np.interp(s[:-1], tr.t[:k + 1], tr.u[:k + 1, j]) for j in range(2)])
    candidates = []
    for guess in (None, {"x": x_guess, "u": u_guess, "T": float(tr.t[k])}):
        try:
            candidates.append(solve_min_time(np.asarray(chi0[:3]), goal, guess=guess, **options))
        except SolverError:
            continue
    if not candidates:
        raise SolverError("ocp", "failed", "no start of the minimum-time OCP converged")
    sol = min(candidates, key=lambda c: c.T)
    ocp_len = float(np.sum(np.linalg.norm(np.diff(sol.x[:, :2], axis=0), axis=1)))
    ip_len = float(np.sum(np.linalg.norm(np.diff(tr.chi[:k + 1, :2], axis=0), axis=1)))
    return Comparison(float(tr.t[k]), float(sol.T), ip_len, ocp_len)
