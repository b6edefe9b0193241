"""Slow reference of Algorithm A.1's default (projected) loop: the block of iterations unrolled into one
SX Function evaluated by the virtual machine, as it was before the compiled, folded iteration. The tests
and ``benchmarks/bench_kernels.py`` compare the two bit for bit."""
import functools

import casadi as ca
import numpy as np

from sensorplan.models.detection import DEFAULT_PANELS, required_panels
from sensorplan.solvers.visibility.controllers import (
    A1_BLOCK, A1Result, clip_control, potential_control, step_detection)


@functools.lru_cache(maxsize=32)
def a1_block(dt: float, panels: int = DEFAULT_PANELS, iterations: int = A1_BLOCK) -> ca.Function:
    f = step_detection(dt, panels)
    u0, g0 = ca.SX.sym("u", 2), ca.SX.sym("g", 2)
    p0 = ca.SX.sym("p")
    q, mean, cov = ca.SX.sym("q_r", 3), ca.SX.sym("mean", 2), ca.SX.sym("cov", 2, 2)
    alpha, gamma, eta, epsilon = (ca.SX.sym(n) for n in ("alpha", "gamma", "eta", "epsilon"))
    v_max, w_max = ca.SX.sym("v_max"), ca.SX.sym("w_max")
    lower, upper = ca.vertcat(-v_max, -w_max), ca.vertcat(v_max, w_max)
    u, p, g, code, count = u0, p0, g0, ca.SX(0), ca.SX(0)
    for _ in range(iterations):
        active = code == 0
        u_full = ca.fmin(ca.fmax(u + eta * g, lower), upper)
        converged = ca.norm_2(u_full - u) <= epsilon
        p_new, g_new = f(u_full, q, mean, cov, alpha, gamma)
        accept = ca.logic_and(active, ca.logic_and(ca.logic_not(converged), p_new >= p))
        u = ca.if_else(accept, u_full, u)
        p = ca.if_else(accept, p_new, p)
        g = ca.if_else(accept, g_new, g)
        count = count + active
        code = ca.if_else(active, ca.if_else(converged, 1, ca.if_else(p_new >= p, 0, 2)), code)
    inputs = [u0, p0, g0, q, mean, cov, alpha, gamma, eta, epsilon, v_max, w_max]
    return ca.Function("a1_block", inputs, [u, p, g, code, count])


def algorithm_a1(situation, params, u0=(0.0, 0.0), eta=1.0, epsilon=1e-3, max_iterations=100,
                 grad_floor=1e-6, far_p_d=0.05) -> A1Result:
    panels = required_panels(situation.robot, situation.mean, situation.cov, params.alpha, params.gamma, minimum=1)
    f = step_detection(params.dt, panels)
    args = [ca.DM(situation.robot), ca.DM(situation.mean), ca.DM(situation.cov), params.alpha, params.gamma]

    def evaluate(u):
        p, g = f.call([ca.DM(u)] + args)
        return float(p), g.full().ravel()

    u = clip_control(u0, params)
    p, g = evaluate(u)
    if grad_floor is not None and p < far_p_d and float(np.linalg.norm(g)) < grad_floor:
        return A1Result(potential_control(situation, params), p, 0, "distance force")
    block = a1_block(params.dt, panels)
    constants = args + [eta, epsilon, params.v_max, params.w_max]
    iteration = 0
    while iteration < max_iterations:
        u_dm, p_dm, g_dm, code, count = block.call([ca.DM(u), p, ca.DM(g)] + constants)
        u, p, g = u_dm.full().ravel(), float(p_dm), g_dm.full().ravel()
        iteration += int(count)
        if int(code) == 1:
            return A1Result(u, p, iteration, "converged")
        if int(code) == 2:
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


def optimized_visibility_controller(situation, u_previous, params) -> np.ndarray:
    return algorithm_a1(situation, params, u0=u_previous).u
