"""Optimized-visibility controllers (4.93)-(4.94), Algorithm A.1, the potential tracker (5.5)-(5.7).

At step ``k`` every controller sees the EKF posterior and the *predicted*
target position distribution ``N(mu_t(k+1), Sigma_t(k+1))`` (4.91), and picks
``u_r(k) = [v_r, w_r]`` in the admissible box ``U = {|v| <= v_max, |w| <= w_max}``
so that the predicted FOV ``S(q_r(k+1))``, ``q_r(k+1) = q_r(k) + B_r u_r``
((2.11); (4.94)'s extra ``dt`` is dropped, see docs/deviations.md, (4.94)), detects the target.

- :func:`algorithm_a1`: the dissertation's gradient ascent (Appendix A.1),
  ``u' = u + eta dP_d/du`` with ``dP_d/du = dP_d/dq_r B_r`` (4.108), (4.116),
  the pose gradient by the corrected boundary integrals in CasADi (checked
  against AD); stops when ``u'`` leaves ``U`` (``literal=True``) or, by
  default, runs projected onto ``U`` until it moves by at most ``epsilon``
  (the iterations run in CasADi blocks, :func:`a1_block`). When P_d's gradient
  vanishes (target far from the FOV) the dissertation suggests an extra
  distance force (end of 4.6.2); we then use the potential tracker's control.
- :func:`potential_control`: the baseline (5.5)-(5.7).
- :class:`OneStepNLP`: (4.93)-(4.94) solved by IPOPT (CasADi ``nlpsol``), the
  reference for Algorithm A.1's step.
- :class:`~sensorplan.solvers.visibility.mpc.InformationMPC`: beyond the dissertation, a receding-horizon
  multiple-shooting OCP (``sensorplan.ocp``) maximising ``sum_k P_d`` over
  ``H`` steps with the target predicted open loop by (5.8)-(5.9).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.detection import (
    DEFAULT_NODES, DEFAULT_PANELS, detection_probability_expr, detection_value_and_boundary_gradient_expr,
    required_panels)
from sensorplan.models.errors import SolverError
from sensorplan.models.angles import wrap_angle
from sensorplan.models.tracking import TrackingParameters, target_noise, target_transition
from sensorplan.models.unicycle import discrete_rhs
from sensorplan.ocp.codegen import compiled
from sensorplan.ocp.interrupts import native_solve, raise_if_interrupted


@dataclass(frozen=True)
class Situation:
    """What a controller needs at step k: robot pose estimate and predicted target position density."""

    robot: np.ndarray  # (3,) estimate of q_r(k)
    mean: np.ndarray  # (2,) mu_t(k+1)
    cov: np.ndarray  # (2, 2) Sigma_t(k+1)
    target: np.ndarray  # (4,) estimate of q_t(k) (used by the MPC's open-loop prediction)
    target_cov: np.ndarray  # (4, 4)


def situation_from_belief(mean: np.ndarray, cov: np.ndarray, params: TrackingParameters) -> Situation:
    """Predict the target one step (5.8)-(5.9) from the joint EKF posterior (7,), (7, 7)."""
    phi = target_transition(params.dt)
    target_mean = phi @ mean[3:7]
    target_cov = phi @ cov[3:7, 3:7] @ phi.T + target_noise(params.dt, params.sigma)
    return Situation(np.asarray(mean[0:3]), target_mean[0:2], target_cov[0:2, 0:2],
                     np.asarray(mean[3:7]), np.asarray(cov[3:7, 3:7]))


@functools.lru_cache(maxsize=32)
def step_detection(dt: float, panels: int = DEFAULT_PANELS) -> ca.Function:
    """``Function('step_pd', [u, q_r, mean, cov, alpha, gamma], [P_d, dP_d/du])``: (4.93), (4.108).

    ``dP_d/du = B_r(k)^T dP_d/dq_r(k+1)`` ((4.108), (4.116) without the extra
    ``dt``), the pose gradient by the corrected boundary integrals
    (:func:`~sensorplan.models.detection.detection_value_and_boundary_gradient_expr`,
    half the cost of reverse AD; ``sensorplan verify detection-gradient-boundary-symbolic-vs-ad``).
    ``panels`` of 20 Gauss-Legendre nodes in the angle.
    """
    u = ca.SX.sym("u", 2)
    q = ca.SX.sym("q_r", 3)
    mean = ca.SX.sym("mean", 2)
    cov = ca.SX.sym("cov", 2, 2)
    alpha = ca.SX.sym("alpha")
    gamma = ca.SX.sym("gamma")
    p, grad_pose = detection_value_and_boundary_gradient_expr(discrete_rhs(q, u, dt), mean, cov, alpha, gamma,
                                                              DEFAULT_NODES, panels)
    b_r = ca.jacobian(discrete_rhs(q, u, dt), u)
    return ca.Function("step_pd", [u, q, mean, cov, alpha, gamma], [p, ca.mtimes(b_r.T, grad_pose)],
                       ["u", "q_r", "mean", "cov", "alpha", "gamma"], ["p_d", "grad"])


@functools.lru_cache(maxsize=32)
def compiled_step_detection(dt: float, panels: int = DEFAULT_PANELS) -> ca.Function:
    """:func:`step_detection` generated to C and compiled (cached on disk; bitwise the virtual machine)."""
    return compiled(step_detection(dt, panels))


A1_BLOCK = 20  # iterations of Algorithm A.1 per CasADi call (the Python call overhead dominates one P_d)

#: Entries of the vectors :func:`a1_block` works on: the iterate ``[u (2), P_d, g (2), code, count]`` and the
#: step's data ``[q_r (3), mean (2), vec(cov) (4), alpha, gamma, eta, epsilon, v_max, w_max]``.
A1_STATE, A1_DATA = 7, 15


@functools.lru_cache(maxsize=32)
def a1_iteration(dt: float, panels: int = DEFAULT_PANELS) -> ca.Function:
    """One step of the projected, monotone A.1 loop: ``(state, data) -> state`` (layout :data:`A1_STATE`).

    ``code`` 0 = still running, 1 = converged (``|P_U(u + eta g) - u| <= epsilon``),
    2 = the full step did not increase P_d (the caller backtracks); ``count``
    counts the iterations run. Same arithmetic as the Python loop of
    :func:`algorithm_a1`; the state is frozen once ``code != 0``.
    """
    f = step_detection(dt, panels)
    state, data = ca.SX.sym("state", A1_STATE), ca.SX.sym("data", A1_DATA)
    u, p, g, code, count = state[0:2], state[2], state[3:5], state[5], state[6]
    q, mean, cov = data[0:3], data[3:5], ca.reshape(data[5:9], 2, 2)
    alpha, gamma, eta, epsilon, v_max, w_max = (data[i] for i in range(9, 15))
    lower, upper = ca.vertcat(-v_max, -w_max), ca.vertcat(v_max, w_max)
    active = code == 0
    u_full = ca.fmin(ca.fmax(u + eta * g, lower), upper)
    converged = ca.norm_2(u_full - u) <= epsilon
    p_new, g_new = f(u_full, q, mean, cov, alpha, gamma)
    accept = ca.logic_and(active, ca.logic_and(ca.logic_not(converged), p_new >= p))
    code_new = ca.if_else(active, ca.if_else(converged, 1, ca.if_else(p_new >= p, 0, 2)), code)
    out = ca.vertcat(ca.if_else(accept, u_full, u), ca.if_else(accept, p_new, p), ca.if_else(accept, g_new, g),
                     code_new, count + active)
    return ca.Function("a1_iteration", [state, data], [out], ["state", "data"], ["next_state"])


@functools.lru_cache(maxsize=32)
def a1_block(dt: float, panels: int = DEFAULT_PANELS, iterations: int = A1_BLOCK) -> ca.Function:
    """``iterations`` steps of :func:`a1_iteration` in one call: ``(state, data) -> state``.

    The iteration is generated to C and compiled (``sensorplan.ocp.codegen``,
    cached on disk; bitwise the virtual machine's arithmetic) and folded
    ``iterations`` times, so one Python call runs the whole block.
    """
    return compiled(a1_iteration(dt, panels)).fold(iterations)


def admissible(u, params: TrackingParameters) -> bool:
    """``u in U``: ``|v| <= v_max`` and ``|w| <= w_max``."""
    return abs(u[0]) <= params.v_max and abs(u[1]) <= params.w_max


def clip_control(u, params: TrackingParameters) -> np.ndarray:
    return np.array([np.clip(u[0], -params.v_max, params.v_max), np.clip(u[1], -params.w_max, params.w_max)])


@dataclass(frozen=True)
class A1Result:
    u: np.ndarray
    p_d: float
    iterations: int
    reason: str  # "converged" | "left U" | "max iterations" | "distance force"


def algorithm_a1(situation: Situation, params: TrackingParameters, u0=(0.0, 0.0), eta: float = 1.0,
                 epsilon: float = 1e-3, max_iterations: int = 100, literal: bool = False,
                 grad_floor: float | None = 1e-6, far_p_d: float = 0.05) -> A1Result:
    """Appendix A.1: gradient ascent on ``P_d[q_r(k+1)]`` in ``u_r`` from ``u0``.

    Parameters
    ----------
    eta, epsilon : float
        Learning rate and stopping threshold (5.3: 1 and 1e-3).
    max_iterations : int
        Safety cap (the print loops ``while 1``); checked after each block of
        :data:`A1_BLOCK` iterations in the default mode.
    literal : bool
        ``True``: exactly the printed loop (stop and keep ``u`` as soon as
        ``u + eta g`` leaves ``U``). ``False`` (default): gradient ascent
        *within* ``U``: the step is projected onto ``U`` and halved until
        ``P_d`` does not decrease; it stops when the projected step
        ``|P_U(u + eta g) - u| <= epsilon``. With ``eta = 1`` the printed loop
        stalls at the first step that leaves ``U`` (common once the target
        moves, as ``|dP_d/du|`` is of order ``dt P_d / sigma``) and can
        oscillate where the curvature exceeds ``2/eta``; see docs/deviations.md.
    grad_floor, far_p_d : float
        When ``P_d < far_p_d`` and ``|dP_d/du| < grad_floor`` at ``u0`` the
        gradient carries no information and the potential tracker's control
        is returned (the extra distance force of 4.6.2); ``grad_floor=None``
        disables it.
    """
    panels = required_panels(situation.robot, situation.mean, situation.cov, params.alpha, params.gamma, minimum=1)
    f = compiled_step_detection(params.dt, panels)
    args = [ca.DM(situation.robot), ca.DM(situation.mean), ca.DM(situation.cov), params.alpha, params.gamma]

    def evaluate(u):
        p, g = f.call([ca.DM(u)] + args)
        return float(p), g.full().ravel()

    u = clip_control(u0, params) if not literal else np.asarray(u0, dtype=float)
    p, g = evaluate(u)
    if grad_floor is not None and p < far_p_d and float(np.linalg.norm(g)) < grad_floor:
        return A1Result(potential_control(situation, params), p, 0, "distance force")
    if literal:
        for iteration in range(1, max_iterations + 1):
            u_new = u + eta * g
            if not admissible(u_new, params):
                return A1Result(u, p, iteration, "left U")
            if np.linalg.norm(u_new - u) <= epsilon:
                return A1Result(u, p, iteration, "converged")
            u = u_new
            p, g = evaluate(u)
        return A1Result(u, p, max_iterations, "max iterations")
    block = a1_block(params.dt, panels)
    data = np.concatenate([situation.robot, situation.mean, np.asarray(situation.cov, float).ravel(order="F"),
                           [params.alpha, params.gamma, eta, epsilon, params.v_max, params.w_max]])
    iteration = 0
    while iteration < max_iterations:
        state = block(np.concatenate([u, [p], g, [0.0, 0.0]]), data).full().ravel()
        u, p, g, code, count = state[0:2], float(state[2]), state[3:5], int(state[5]), int(state[6])
        iteration += count
        if code == 1:
            return A1Result(u, p, iteration, "converged")
        if code == 2:  # the full step failed to increase P_d: halve it (rare)
            u_full = clip_control(u + eta * g, params)
            step = 0.5
            while True:
                u_new = u + step * (u_full - u)
                p_new, g_new = evaluate(u_new)
                if p_new >= p or step < 1e-6:
                    break
                step *= 0.5
            u, p, g = u_new, p_new, g_new
    return A1Result(u, p, iteration, "max iterations")


def inscribed_circle_offset(alpha: float, gamma: float) -> float:
    """Distance (m) from the robot, along its heading, to the centre ``x_p`` of the largest circle
    inscribed in the sector FOV of opening ``alpha`` (rad) and radius ``gamma`` (m), (5.5)."""
    return gamma / (1.0 + math.sin(0.5 * alpha)) if alpha < math.pi else 0.5 * gamma


def inscribed_circle_center(robot, alpha: float, gamma: float) -> np.ndarray:
    """Centre ``x_p`` of the largest circle inscribed in the sector FOV (5.5)."""
    distance = inscribed_circle_offset(alpha, gamma)
    return np.asarray(robot[:2]) + distance * np.array([math.cos(robot[2]), math.sin(robot[2])])


def potential_control(situation: Situation, params: TrackingParameters, a_p: float = 2.0,
                      b_p: float = 1.0, c_p: float = 1.0) -> np.ndarray:
    """Potential tracker (5.5)-(5.7), clipped to ``U``.

    ``f_p = c_p (x_p - mu_t)``; ``v = a_p |f_p| cos(theta_p)``,
    ``w = b_p |f_p| sin(theta_p)``, ``theta_p`` the angle from the heading to
    the direction ``x_p -> mu_t``. The constants are not given in the print;
    ``a_p c_p = 2 /s`` saturates the speed 1.5 m from the target, ``b_p c_p = 1 /(m s)``.
    """
    x_p = inscribed_circle_center(situation.robot, params.alpha, params.gamma)
    to_target = situation.mean - x_p
    force = c_p * float(np.linalg.norm(to_target))
    theta_p = float(wrap_angle(math.atan2(to_target[1], to_target[0]) - situation.robot[2]))
    return clip_control([a_p * force * math.cos(theta_p), b_p * force * math.sin(theta_p)], params)


class OneStepNLP:
    """(4.93)-(4.94) as an NLP in ``u_r`` solved by IPOPT: ``max P_d[q_r(k+1)]`` s.t. ``u_r in U``."""

    def __init__(self, params: TrackingParameters):
        self.params = params
        u = ca.SX.sym("u", 2)
        p = ca.SX.sym("p", 3 + 2 + 4 + 2)
        q, mean, cov = p[0:3], p[3:5], ca.reshape(p[5:9], 2, 2)
        objective = -detection_probability_expr(discrete_rhs(q, u, params.dt), mean, cov, p[9], p[10])
        options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-12}
        self.solver = ca.nlpsol("one_step_pd", "ipopt", {"x": u, "p": p, "f": objective}, options)

    def solve(self, situation: Situation, u0=(0.0, 0.0)):
        """Return ``(u*, P_d*)``; raise :class:`SolverError` if IPOPT fails."""
        prm = self.params
        p = np.concatenate([situation.robot, situation.mean, np.asarray(situation.cov).ravel(order="F"),
                            [prm.alpha, prm.gamma]])
        with native_solve("ipopt"):
            result = self.solver(x0=u0, p=p, lbx=[-prm.v_max, -prm.w_max], ubx=[prm.v_max, prm.w_max])
        stats = self.solver.stats()
        raise_if_interrupted("ipopt", stats.get("return_status"))
        if not stats["success"]:
            raise SolverError("ipopt", stats["return_status"], "one-step P_d problem (4.93)-(4.94)")
        return np.asarray(result["x"]).ravel(), -float(result["f"])


def optimized_visibility_controller(situation: Situation, u_previous, params: TrackingParameters) -> np.ndarray:
    """Closed-loop controller: Algorithm A.1 warm-started at the previous control (eta = 1, epsilon = 1e-3)."""
    return algorithm_a1(situation, params, u0=u_previous).u


def potential_controller(situation: Situation, u_previous, params: TrackingParameters) -> np.ndarray:
    """Closed-loop controller: the potential tracker (5.5)-(5.7)."""
    return potential_control(situation, params)
