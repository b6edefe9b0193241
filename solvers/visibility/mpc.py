"""Information MPC: receding-horizon multiple shooting maximising summed P_d (beyond the dissertation).

At step ``k`` solve, on the ``sensorplan.ocp`` multiple-shooting core,

.. math:: \\max_{u_0..u_{H-1}} \\sum_{j=0}^{H-1} P_d[q_r(j+1); \\mu_t(k+j+1), \\Sigma_t(k+j+1)]
          - w_d \\|x_p(q_r(H)) - \\mu_t(k+H)\\|^2

s.t. the discrete unicycle (2.11)-(2.12), ``q_r(0) = q̂_r(k)``, ``u_j in U``.
The target is predicted open loop by (5.8)-(5.9) from the EKF posterior
(no future measurements): after ``n`` steps the position mean is
``mu + n dt v`` and the position covariance
``P_pp + n dt (P_pv + P_vp) + n^2 dt^2 P_vv + n Q_pp + dt (Q_pv + Q_vp) n(n-1)/2
+ dt^2 Q_vv (n-1) n (2n-1)/6`` (sums of ``Phi^j Q Phi^jT``), written in
``n = t/dt + 1`` so one OCP serves every step through its parameters. The
small terminal distance term (``w_d = 1e-3``; ``x_p`` the inscribed-circle
centre of 5.5) is the MPC's distance force: it steers when every P_d vanishes
and changes the optimum by at most ``w_d`` times a squared distance elsewhere.
Only the first control is applied; the next solve is warm-started from the
shifted solution. H = 1 is the one-step problem (4.93)-(4.94).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from sensorplan.models.detection import detection_probability_expr
from sensorplan.models.tracking import TrackingParameters, target_noise
from sensorplan.models.unicycle import discrete_rhs
from sensorplan.ocp.problem import OCP
from sensorplan.solvers.visibility.controllers import Situation, inscribed_circle_offset, potential_control
from sensorplan.solvers.visibility.simulation import unicycle_step


def _sym2(v):
    return ca.reshape(v, 2, 2)


class InformationMPC:
    """Receding-horizon P_d maximisation; call as a closed-loop controller ``(situation, u_prev, params) -> u``."""

    def __init__(self, params: TrackingParameters, horizon: int = 5, distance_weight: float = 1e-3,
                 max_iterations: int = 50):
        self.params = params
        self.horizon = horizon
        dt = params.dt
        ocp = OCP(N=horizon, T=horizon * dt)
        q = ocp.state("q", 3)
        u = ocp.control("u", 2)
        q0 = ocp.parameter("q0", 3)
        mu = ocp.parameter("mu", 2)
        vel = ocp.parameter("vel", 2)
        p_pp, p_pv, p_vv = (_sym2(ocp.parameter(name, 4)) for name in ("P_pp", "P_pv_sym", "P_vv"))
        q_t = target_noise(dt, params.sigma)
        q_pp, q_pv, q_vv = q_t[0:2, 0:2], q_t[0:2, 2:4] + q_t[2:4, 0:2], q_t[2:4, 2:4]

        def predicted(n):
            mean = mu + n * dt * vel
            cov = (p_pp + n * dt * p_pv + n**2 * dt**2 * p_vv + n * q_pp
                   + dt * q_pv * n * (n - 1) / 2 + dt**2 * q_vv * (n - 1) * n * (2 * n - 1) / 6)
            return mean, cov

        ocp.set_discrete(discrete_rhs(q, u, dt))
        mean, cov = predicted(ocp.t / dt + 1)
        ocp.add_stage_cost(-detection_probability_expr(discrete_rhs(q, u, dt), mean, cov,
                                                       params.alpha, params.gamma))
        mean_h, _ = predicted(horizon)
        inscribed = inscribed_circle_offset(params.alpha, params.gamma)
        x_p = q[0:2] + inscribed * ca.vertcat(ca.cos(q[2]), ca.sin(q[2]))
        ocp.add_terminal_cost(distance_weight * ca.sumsqr(x_p - mean_h))
        ocp.subject_to_initial(q == q0)
        ocp.set_bounds(u, [-params.v_max, -params.w_max], [params.v_max, params.w_max])
        self.ocp = ocp
        self.options = {"ipopt.max_iter": max_iterations, "ipopt.tol": 1e-8}
        self._previous = None
        self.failures = 0

    def parameters(self, situation: Situation) -> dict:
        t, c = situation.target, situation.target_cov
        return {"q0": situation.robot, "mu": t[0:2], "vel": t[2:4],
                "P_pp": c[0:2, 0:2].ravel(order="F"), "P_pv_sym": (c[0:2, 2:4] + c[2:4, 0:2]).ravel(order="F"),
                "P_vv": c[2:4, 2:4].ravel(order="F")}

    def plan(self, situation: Situation, u_previous=None):
        """Solve the OCP; return the :class:`~sensorplan.ocp.solution.Solution` (``success`` may be False)."""
        if self._previous is None:
            u_guess = np.tile(np.zeros(2) if u_previous is None else u_previous, (self.horizon, 1))
        else:
            u_guess = np.vstack([self._previous.u[1:], self._previous.u[-1:]])
        q_guess = [np.asarray(situation.robot, float)]
        for k in range(self.horizon):  # (2.11)-(2.12) in floats: the same numbers as discrete_rhs
            q_guess.append(unicycle_step(q_guess[-1], u_guess[k], self.params.dt))
        return self.ocp.solve(params=self.parameters(situation), guess={"q": np.array(q_guess), "u": u_guess},
                              options=self.options, strict=False)

    def __call__(self, situation: Situation, u_previous, params: TrackingParameters) -> np.ndarray:
        solution = self.plan(situation, u_previous)
        if not solution.success:
            # IPOPT stopped (usually at its iteration cap): count it; its iterate respects the
            # control bounds, so its first control is still admissible unless it is not finite
            self.failures += 1
            if not np.all(np.isfinite(solution.u[0])):
                self._previous = None
                return potential_control(situation, params)
        self._previous = solution
        return np.clip(solution.u[0], [-params.v_max, -params.w_max], [params.v_max, params.w_max])
