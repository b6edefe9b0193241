"""The hybrid ADP learner as it was before its speed work: the slow reference of
:mod:`sensorplan.solvers.switched.adp` (functions, descent cycle and learner in one file).

Every function is built per learner with the scales as constants, evaluated by CasADi's
virtual machine (``jit`` used CasADi's own JIT), and the Levenberg-Marquardt Jacobians
are converted through ``DM``. ``tests/switched/adp/test_fast_equals_reference.py`` checks
that the fast learner gives the same bits.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np
from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, SwitchedProblem
from sensorplan.solvers.switched.adp.networks import MLP
from sensorplan.solvers.switched.adp.problem import ModeFunctions, mode_functions

# Gauss-Legendre nodes and weights on [0, 1]; 3 points integrate polynomials of degree 5 exactly.
_GL_NODES = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0


def compiled(function: ca.Function, jit: bool) -> ca.Function:
    """``function`` JIT-compiled to C (``-O1``, CasADi ``shell`` compiler) if ``jit``, else as is.

    Compilation takes seconds and only changes speed (results agree to rounding);
    if no compiler works the function is returned uncompiled.
    """
    if not jit:
        return function
    sx_in = function.sx_in()
    try:
        return ca.Function(function.name(), sx_in, function.call(sx_in),
                           {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}})
    except RuntimeError:
        return function


@dataclass(frozen=True)
class Scales:
    """Fixed affine scalings of the network inputs and outputs.

    ``x_scale`` (n,) divides the state, time enters as ``k / N``; the critic
    outputs ``lambda_scale * NN``; the actor outputs ``u_scale * NN`` (or
    ``u_max * tanh(NN)`` for bounded controls); ``curvature`` (scalar) is the
    curvature of the actor objective in u that normalises the rate of (6.13).
    """

    x_scale: np.ndarray
    lambda_scale: np.ndarray
    u_scale: np.ndarray
    curvature: float


@dataclass(frozen=True)
class NetworkFunctions:
    """Scaled networks as functions of (state, time index, weights).

    critic : ``(x, k, w_lambda) -> lambda`` (n,), one critic per mode (same structure)
    actor : ``(x, k, w_c) -> u`` (m,), one actor per mode
    mode : ``(x, xi_onehot, k, w_a) -> logits`` (E,), the discrete actor ``NN_a``
    """

    critic_net: MLP
    actor_net: MLP
    mode_net: MLP
    critic: ca.Function
    actor: ca.Function
    mode: ca.Function


def network_functions(problem: ModeFunctions, scales: Scales, critic_hidden, actor_hidden,
                      mode_hidden, anchored: bool = False) -> NetworkFunctions:
    """The scaled networks; ``anchored``: critic and actor outputs minus their value at ``x = 0`` (same k),
    so that ``lambda(0, k) = 0`` and ``c(0, k) = 0`` hold exactly (regulators, see :func:`origin_is_equilibrium`)."""
    n, m, E, N = problem.n_states, problem.n_controls, problem.n_modes, problem.N
    critic_net = MLP(n + 1, n, tuple(critic_hidden), "critic")
    actor_net = MLP(n + 1, m, tuple(actor_hidden), "actor")
    mode_net = MLP(n + E + 1, E, tuple(mode_hidden), "mode_actor")
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    xi = ca.SX.sym("xi", E)
    z = ca.vertcat(x / ca.DM(scales.x_scale), k / N)
    wl = ca.SX.sym("w_lambda", critic_net.n_weights)
    wc = ca.SX.sym("w_c", actor_net.n_weights)
    wa = ca.SX.sym("w_a", mode_net.n_weights)
    z0 = ca.vertcat(ca.DM.zeros(n), k / N)
    lam = ca.DM(scales.lambda_scale) * (critic_net.expression(z, wl) - (critic_net.expression(z0, wl) if anchored else 0))
    raw_u = actor_net.expression(z, wc) - (actor_net.expression(z0, wc) if anchored else 0)
    if problem.u_max is None:
        u = ca.DM(scales.u_scale) * raw_u
    else:
        u = ca.DM(problem.u_max) * ca.tanh(raw_u)
    logits = mode_net.expression(ca.vertcat(z[:n], xi, z[n]), wa)
    return NetworkFunctions(
        critic_net, actor_net, mode_net,
        ca.Function("critic", [x, k, wl], [lam], ["x", "k", "w"], ["lambda"]),
        ca.Function("actor", [x, k, wc], [u], ["x", "k", "w"], ["u"]),
        ca.Function("mode_actor", [x, xi, k, wa], [logits], ["x", "xi", "k", "w"], ["logits"]),
    )


def origin_is_equilibrium(problem: ModeFunctions, tol: float = 1e-12) -> bool:
    """True if ``x = 0, u = 0`` is an equilibrium of every mode where every ``L_nu`` and phi vanish with their gradients.

    A regulator such as (6.15)-(6.17). Then for every policy with ``c(0, k) = 0`` the DHP recurrence
    (6.7)-(6.8) gives ``lambda(0, k) = 0`` at every k (induction from ``dphi/dx(0) = 0``), and with
    nonnegative costs ``u = 0`` is optimal at ``x = 0``: the ``anchored`` networks of
    :func:`network_functions` build both facts in. Checked by AD of the problem's functions at that one point.
    """
    n, m = problem.n_states, problem.n_controls
    x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
    phi = problem.terminal(x)
    checks = [phi, ca.gradient(phi, x)]
    for f, L in zip(problem.dynamics, problem.stage):
        checks += [f(x, u), L(x, u), ca.gradient(L(x, u), ca.vertcat(x, u))]
    values = ca.Function("at_origin", [x, u], [ca.vertcat(*checks)])(np.zeros(n), np.zeros(m))
    return bool(np.all(np.abs(np.asarray(values)) <= tol))


def _next_costate(problem, nets, x_next, k_next, w_lambda, last):
    """lambda(k+1) from the critic, or dphi/dx at k+1 = N (boundary condition (6.8))."""
    return ca.if_else(last, terminal_gradient(problem)(x_next), nets.critic(x_next, k_next, w_lambda))


def terminal_gradient(problem: ModeFunctions) -> ca.Function:
    """``x -> dphi/dx (n,)``, the boundary condition (6.8), by AD."""
    x = ca.SX.sym("x", problem.n_states)
    return ca.Function("phi_x", [x], [ca.gradient(problem.terminal(x), x)])


def dhp_terms_function(problem: ModeFunctions, nets: NetworkFunctions) -> ca.Function:
    """``(x, k, W_c (n_c, E)) -> b (n, E), A (n*n, E)``: (6.7) as ``lambda = b + A' lambda(k+1)``.

    For each mode nu: ``b = L_x + c_x' L_u`` and ``A = f_x + f_u c_x`` (column-major),
    with ``c = NN_c^nu`` and every Jacobian from AD.
    """
    n, E = problem.n_states, problem.n_modes
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    bs, As = [], []
    for nu in range(E):
        u = nets.actor(x, k, Wc[:, nu])
        # AD of L(x, c(x)) and f(x, c(x)) in x gives the total derivatives L_x + c_x' L_u, f_x + f_u c_x
        bs.append(ca.gradient(problem.stage[nu](x, u), x))
        As.append(ca.reshape(ca.jacobian(problem.dynamics[nu](x, u), x), n * n, 1))
    return ca.Function("dhp_terms", [x, k, Wc], [ca.horzcat(*bs), ca.horzcat(*As)],
                       ["x", "k", "W_c"], ["b", "A"]).expand()


def critic_target_function(problem: ModeFunctions, nets: NetworkFunctions, N_samples: int) -> ca.Function:
    """``(W_lambda (n_l, E), X_next, K_next, next_mode (E, S), last (1, S), b, A) -> targets (n, S)``.

    The dual-heuristic target of (6.7) (the printed (6.14) is garbled; see docs/deviations.md, (6.14))
    ``lambda_target(k) = b(k) + A(k)' lambda(k+1)`` with ``lambda(k+1)`` from the
    critic of the next mode ``xi(k+1) = nu(k)`` at ``x(k+1)``, or the boundary
    condition (6.8) ``dphi/dx(x(N))`` where ``last`` is 1.
    """
    n, E = problem.n_states, problem.n_modes
    Wl = ca.SX.sym("W", nets.critic_net.n_weights, E)
    x_next, k_next = ca.SX.sym("x_next", n), ca.SX.sym("k_next")
    next_mode, last = ca.SX.sym("next_mode", E), ca.SX.sym("last")
    b, A = ca.SX.sym("b", n), ca.SX.sym("A", n * n)
    lam_next = sum(next_mode[e] * _next_costate(problem, nets, x_next, k_next, Wl[:, e], last) for e in range(E))
    target = b + ca.reshape(A, n, n).T @ lam_next
    sample = ca.Function("critic_target", [Wl, x_next, k_next, next_mode, last, b, A], [target]).expand()
    return sample.map("map", "serial", N_samples, [0], [])


def critic_gradient_function(problem: ModeFunctions, nets: NetworkFunctions, scales: Scales,
                             N_samples: int, jit: bool = False) -> ca.Function:
    """``(W_lambda, X, K, targets, mask (E, S)) -> (gradient (n_l, E), rms residual)``.

    The critic loss ``1/(2S) sum_k sum_xi mask_xi(k) |(lambda^xi(x(k), k) - target(k)) / s_lambda|^2``
    (targets held fixed) and its gradient by AD; the residual is the RMS of the
    scaled differences over the masked terms.
    """
    n, E = problem.n_states, problem.n_modes
    nl = nets.critic_net.n_weights
    Wl = ca.SX.sym("W", nl, E)
    x, k = ca.SX.sym("x", n), ca.SX.sym("k")
    target, mask = ca.SX.sym("target", n), ca.SX.sym("mask", E)
    inv_scale = ca.DM(1.0 / scales.lambda_scale)
    loss = sum(0.5 * mask[e] * ca.sumsqr((nets.critic(x, k, Wl[:, e]) - target) * inv_scale) for e in range(E))
    grad = ca.reshape(ca.gradient(loss, ca.vec(Wl)), nl, E)
    sample = compiled(ca.Function("critic_sample", [Wl, x, k, target, mask], [grad, 2 * loss]).expand(), jit)
    summed = sample.map("map", "serial", N_samples, [0], [0, 1])
    W_in = ca.MX.sym("W", nl, E)
    X, K = ca.MX.sym("X", n, N_samples), ca.MX.sym("K", 1, N_samples)
    T, Mask = ca.MX.sym("targets", n, N_samples), ca.MX.sym("mask", E, N_samples)
    g, sq = summed(W_in, X, K, T, Mask)
    n_terms = n * ca.fmax(ca.sum2(ca.sum1(Mask)), 1)
    return ca.Function("critic_gradient", [W_in, X, K, T, Mask], [g / N_samples, ca.sqrt(sq / n_terms)],
                       ["W", "X", "K", "targets", "mask"], ["gradient", "residual"])


def _control_gradient_function(problem: ModeFunctions, nu: int) -> ca.Function:
    """``(x, u, lambda_next) -> L_u + f_u' lambda_next`` (the bracket of (6.13), sign corrected)."""
    x = ca.SX.sym("x", problem.n_states)
    u = ca.SX.sym("u", problem.n_controls)
    lam = ca.SX.sym("lambda_next", problem.n_states)
    q = problem.stage[nu](x, u) + ca.dot(lam, problem.dynamics[nu](x, u))
    return ca.Function(f"G_u_{nu + 1}", [x, u, lam], [ca.gradient(q, u)])


def actor_gradient_function(problem: ModeFunctions, nets: NetworkFunctions, scales: Scales,
                        N_samples: int, jit: bool = False) -> ca.Function:
    """The direction of the actor rule (6.13) for every mode over the trajectory (B.2).

    ``Delta w_c^nu = -eps * gradient``, ``gradient = 1 / (S h s_u^2) sum_k (dc_nu/dw)' [L_u + f_u' lambda^nu(x^nu(k+1), k+1)]``
    with ``x^nu(k+1) = f_nu(x(k), c_nu(x(k), k))``, the critic of mode nu (or (6.8)
    at k+1 = N), and ``h`` the control curvature of :class:`Scales` (see
    ``docs/deviations.md``: the print's minus sign before ``dL/du`` is a typo).
    """
    n, E = problem.n_states, problem.n_modes
    nc, nl = nets.actor_net.n_weights, nets.critic_net.n_weights
    Wc = ca.SX.sym("W_c", nc, E)
    Wct = ca.SX.sym("W_c_fixed", nc, E)
    Wl = ca.SX.sym("W_lambda", nl, E)
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    last = ca.SX.sym("last")
    u_norm = scales.u_scale if problem.u_max is None else problem.u_max
    weight = 1.0 / (scales.curvature * float(np.mean(np.square(u_norm))))
    obj = 0
    for nu in range(E):
        u_fixed = nets.actor(x, k, Wct[:, nu])
        x_next = problem.dynamics[nu](x, u_fixed)
        lam_next = _next_costate(problem, nets, x_next, k + 1, Wl[:, nu], last)
        g = _control_gradient_function(problem, nu)(x, u_fixed, lam_next)
        obj += weight * ca.dot(g, nets.actor(x, k, Wc[:, nu]))
    grad = ca.reshape(ca.gradient(obj, ca.vec(Wc)), nc, E)
    sample = compiled(ca.Function("actor_sample", [Wc, Wct, Wl, x, k, last], [grad]).expand(), jit)
    summed = sample.map("map", "serial", N_samples, [0, 1, 2], [0])
    Wc_in = ca.MX.sym("W_c", nc, E)
    Wl_in = ca.MX.sym("W_lambda", nl, E)
    X = ca.MX.sym("X", n, N_samples)
    K = ca.MX.sym("K", 1, N_samples)
    L = ca.MX.sym("last", 1, N_samples)
    g = summed(Wc_in, Wc_in, Wl_in, X, K, L)
    return ca.Function("actor_gradient", [Wc_in, Wl_in, X, K, L], [g / N_samples],
                       ["W_c", "W_lambda", "X", "K", "last"], ["gradient"])


def hamiltonian_function(problem: ModeFunctions, nets: NetworkFunctions) -> ca.Function:
    """``(x, k, W_c, W_lambda, last) -> H (E,), U (m, E), X_next (n, E)``: the mode criterion (6.11)-(6.12).

    ``H_nu = L_nu(x, u_nu) + V(x_nu(k+1)) - V(x_bar)`` with ``x_bar`` the mean of the
    candidate next states: the value difference is the line integral of the
    critic costate ``lambda^nu`` from ``x_bar`` to ``x_nu(k+1)`` (3-point
    Gauss-Legendre, exact for quadratic V). The printed (6.12) uses
    ``lambda' f_nu`` instead, which for a quadratic V is ``2 V`` (see
    ``docs/deviations.md``). At ``k+1 = N`` the integrand is ``dphi/dx`` (6.8).
    """
    n, E = problem.n_states, problem.n_modes
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    last = ca.SX.sym("last")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    Wl = ca.SX.sym("W_lambda", nets.critic_net.n_weights, E)
    U = [nets.actor(x, k, Wc[:, nu]) for nu in range(E)]
    X_next = [problem.dynamics[nu](x, U[nu]) for nu in range(E)]
    x_bar = sum(X_next) / E
    H = []
    for nu in range(E):
        step = X_next[nu] - x_bar
        dV = sum(w * ca.dot(_next_costate(problem, nets, x_bar + s * step, k + 1, Wl[:, nu], last), step)
                 for s, w in zip(_GL_NODES, _GL_WEIGHTS))
        H.append(problem.stage[nu](x, U[nu]) + dV)
    return ca.Function("hamiltonian", [x, k, Wc, Wl, last], [ca.vertcat(*H), ca.horzcat(*U), ca.horzcat(*X_next)],
                       ["x", "k", "W_c", "W_lambda", "last"], ["H", "U", "X_next"]).expand()


def policy_step_function(problem: ModeFunctions, nets: NetworkFunctions) -> ca.Function:
    """``(x, xi_onehot, k, W_c, w_a) -> logits (E,), U (m, E), X_next (n, E)`` for simulation."""
    n, E = problem.n_states, problem.n_modes
    x = ca.SX.sym("x", n)
    xi = ca.SX.sym("xi", E)
    k = ca.SX.sym("k")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    wa = ca.SX.sym("w_a", nets.mode_net.n_weights)
    U = [nets.actor(x, k, Wc[:, nu]) for nu in range(E)]
    X_next = [problem.dynamics[nu](x, U[nu]) for nu in range(E)]
    return ca.Function("policy_step", [x, xi, k, Wc, wa],
                       [nets.mode(x, xi, k, wa), ca.horzcat(*U), ca.horzcat(*X_next)]).expand()


def regression_function(net_function: ca.Function, n_weights: int, n_in: list, n_out: int,
                        output_scale, S: int, jit: bool = False) -> ca.Function:
    """``(w, inputs..., Y) -> (loss, grad)``: ``1/(2S) sum |(net(inputs; w) - y) / scale|^2``."""
    w = ca.SX.sym("w", n_weights)
    ins = [ca.SX.sym(f"in{i}", d) for i, d in enumerate(n_in)]
    y = ca.SX.sym("y", n_out)
    r = (net_function(*ins, w) - y) / ca.DM(output_scale)
    loss = 0.5 * ca.sumsqr(r)
    sample = compiled(ca.Function("fit_sample", [w, *ins, y], [loss, ca.gradient(loss, w)]).expand(), jit)
    summed = sample.map("map", "serial", S, [0], [0, 1])
    w_in = ca.MX.sym("w", n_weights)
    args = [ca.MX.sym(f"in{i}", d, S) for i, d in enumerate([*n_in, n_out])]
    loss_sum, grad_sum = summed(w_in, *args)
    return ca.Function("fit", [w_in, *args], [loss_sum / S, grad_sum / S])


def classifier_function(nets: NetworkFunctions, n: int, E: int, S: int, jit: bool = False) -> ca.Function:
    """``(w_a, X, XI, K, labels) -> (loss, grad)``: mean cross-entropy of ``NN_a`` (supervised, B.2 line 10)."""
    w = ca.SX.sym("w", nets.mode_net.n_weights)
    x, xi, k, label = ca.SX.sym("x", n), ca.SX.sym("xi", E), ca.SX.sym("k"), ca.SX.sym("label", E)
    logits = nets.mode(x, xi, k, w)
    top = ca.mmax(logits)
    loss = top + ca.log(ca.sum1(ca.exp(logits - top))) - ca.dot(label, logits)
    sample = compiled(ca.Function("ce_sample", [w, x, xi, k, label], [loss, ca.gradient(loss, w)]).expand(), jit)
    summed = sample.map("map", "serial", S, [0], [0, 1])
    w_in = ca.MX.sym("w", nets.mode_net.n_weights)
    args = [ca.MX.sym(nm, d, S) for nm, d in (("X", n), ("XI", E), ("K", 1), ("labels", E))]
    loss_sum, grad_sum = summed(w_in, *args)
    return ca.Function("classifier_fit", [w_in, *args], [loss_sum / S, grad_sum / S])




def fit_jacobian_function(net: ca.Function, n_weights: int, n_states: int, output_scale, S: int) -> ca.Function:
    """``(w, X (n, S), K (1, S)) -> Y (p, S), J' (n_weights, S p)``: scaled outputs and their weight Jacobians
    (column ``s p + i`` of ``J'`` is the gradient of output ``i`` at sample ``s``)."""
    w = ca.SX.sym("w", n_weights)
    x, k = ca.SX.sym("x", n_states), ca.SX.sym("k")
    y = net(x, k, w) / ca.DM(output_scale)
    jac_t = ca.densify(ca.jacobian(y, w).T)
    return ca.Function("fit_jacobian", [w, x, k], [y, jac_t]).expand().map(S, "serial")


def levenberg_marquardt(jac_fn: ca.Function, w: np.ndarray, X: np.ndarray, K: np.ndarray, targets: np.ndarray,
                        iterations: int = 30, mu: float = 1e-3, tol: float = 1e-8, rtol: float = 1e-4) -> tuple:
    """Fit ``net(X, K; w)`` to ``targets`` (scaled, (p, S)) in least squares by Levenberg-Marquardt.

    Steps ``dw = -J' (J J' + mu I)^{-1} r`` (the sample-space form: fewer residuals than
    weights), accepted if they lower ``|r|^2`` (then ``mu /= 3``), else ``mu *= 4``; stops when
    the RMS residual is below ``max(tol, rtol * initial RMS)``.
    Returns the weights and the final RMS residual.
    """
    def residual(weights):
        Y, J_t = (v.full() for v in jac_fn(weights, X, K))
        return (Y - targets).T.ravel(), J_t.T

    r, J = residual(w)
    goal = max(tol, rtol * np.sqrt(np.mean(r ** 2)))
    for _ in range(iterations):
        if np.sqrt(np.mean(r ** 2)) < goal:
            break
        while mu < 1e10:
            candidate = w - J.T @ np.linalg.solve(J @ J.T + mu * np.eye(len(r)), r)
            r_new, J_new = residual(candidate)
            if r_new @ r_new < r @ r:
                w, r, J, mu = candidate, r_new, J_new, mu / 3
                break
            mu *= 4
        else:
            break
    return w, float(np.sqrt(np.mean(r ** 2)))


def control_gradient_function(problem, nets: NetworkFunctions) -> ca.Function:
    """``(x, k, W_c, W_lambda, last) -> U (m, E), G (m, E)``: each actor's control at ``x`` and the
    bracket of (6.13) ``L_u + f_u' lambda^nu(f_nu(x, u), k+1)`` (or ``dphi/dx`` at ``k+1 = N``, (6.8))."""
    n, E = problem.n_states, problem.n_modes
    x, k, last = ca.SX.sym("x", n), ca.SX.sym("k"), ca.SX.sym("last")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    Wl = ca.SX.sym("W_lambda", nets.critic_net.n_weights, E)
    U, G = [], []
    for nu in range(E):
        u = nets.actor(x, k, Wc[:, nu])
        lam = _next_costate(problem, nets, problem.dynamics[nu](x, u), k + 1, Wl[:, nu], last)
        U.append(u)
        G.append(_control_gradient_function(problem, nu)(x, u, lam))
    return ca.Function("control_gradient", [x, k, Wc, Wl, last], [ca.horzcat(*U), ca.horzcat(*G)]).expand()


def trajectory_terms_function(problem) -> ca.Function:
    """``(X (n, N), U (m, N), onehot (E, N)) -> b (n, N), A (n*n, N)``: ``L_x`` and ``f_x`` (column-major)
    of the mode used at each step, by AD."""
    n, m, E = problem.n_states, problem.n_controls, problem.n_modes
    x, u, onehot = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("onehot", E)
    L = sum(onehot[e] * problem.stage[e](x, u) for e in range(E))
    f = sum(onehot[e] * problem.dynamics[e](x, u) for e in range(E))
    one = ca.Function("trajectory_terms", [x, u, onehot], [ca.gradient(L, x), ca.reshape(ca.jacobian(f, x), n * n, 1)])
    return one.expand().map(problem.N, "serial")


class DescentCycle:
    """The cycle of the module docstring; call it as ``learner.cycle``: ``(w, roll) -> (roll, residual, accuracy)``.

    Parameters
    ----------
    learner : sensorplan.solvers.switched.adp.hybrid.HybridADP
    step : float
        ``alpha``: the first step and the off-mode steps are ``-alpha g / h`` (1 is a Newton
        step for the curvature ``h``).
    max_backtracks : int
        Halvings of the step tried per cycle before the cycle keeps the current policy.
    saturation : float
        Control targets are clipped to ``saturation * u_max`` (the actors' ``tanh``
        output reaches ``u_max`` only asymptotically), or to the current control if larger.
    explore_cycles : int
        Cycles of actor adaptation given to a mode sequence proposed by the Hamiltonian (6.11)
        but rejected with the unadapted actors (0: no exploration).
    explore_below : float
        Explore only when the cycle lowered the cost by less than this fraction.

    Attributes
    ----------
    steps : list of float
        The accepted step length of every cycle (0: no lower cost found).
    """

    def __init__(self, learner, step: float = 0.1, max_backtracks: int = 8, saturation: float = 0.999,
                 explore_cycles: int = 12, explore_below: float = 1e-3):
        p, nets, scales = learner.problem, learner.nets, learner.scales
        self.learner, self.alpha = learner, float(step)
        self.max_backtracks, self.saturation = int(max_backtracks), float(saturation)
        N = p.N
        self.critic_fit = fit_jacobian_function(nets.critic, nets.critic_net.n_weights, p.n_states,
                                                scales.lambda_scale, N)
        self.u_norm = np.asarray(scales.u_scale if p.u_max is None else p.u_max, dtype=float)
        self.actor_fit = fit_jacobian_function(nets.actor, nets.actor_net.n_weights, p.n_states, self.u_norm, N)
        self.gradient = control_gradient_function(p, nets).map(N, "serial")
        self.trajectory_terms = trajectory_terms_function(p)
        self.inverse_hessian, self.previous, self.steps = None, None, []
        self.explore_cycles, self.explore_below, self.explored = int(explore_cycles), float(explore_below), set()

    def costates(self, roll) -> np.ndarray:
        """``lambda(k) = L_x + f_x' lambda(k+1)``, ``lambda(N) = dphi/dx`` along ``roll`` (n, N)."""
        p = self.learner.problem
        onehot = np.eye(p.n_modes)[roll.modes - 1].T
        b, A = (np.asarray(v) for v in self.trajectory_terms(roll.x[:-1].T, roll.u.T, onehot))
        return self.learner.backward_costates(b, A, roll.x[-1])

    def adapt_critic(self, w, roll) -> float:
        """LM fit of every critic to :meth:`costates` (by (6.10) every mode's critic, ``share_costate``)."""
        learner = self.learner
        targets = self.costates(roll) / learner.scales.lambda_scale[:, None]
        residuals = []
        for xi in range(learner.problem.n_modes):
            w.critic[:, xi], res = levenberg_marquardt(self.critic_fit, w.critic[:, xi], roll.x[:-1].T,
                                                       learner.k, targets)
            residuals.append(res)
        return float(max(residuals))

    def control_gradients(self, w, roll) -> tuple:
        """Every actor's control ``U`` and the bracket ``g`` of (6.13) at the visited states, each (m, E, N)."""
        learner = self.learner
        p = learner.problem
        U, G = (np.asarray(v) for v in self.gradient(roll.x[:-1].T, learner.k, w.actor, w.critic, learner.last))
        shape = (p.n_controls, p.n_modes, p.N)
        return U.reshape(shape, order="F"), G.reshape(shape, order="F")

    def clip(self, u, current):
        """Controls ``u`` (m, N) clipped to ``saturation * u_max``, or to ``|current|`` where that is larger."""
        u_max = self.learner.problem.u_max
        if u_max is None:
            return u
        bound = np.maximum(self.saturation * u_max[:, None], np.abs(current))
        return np.clip(u, -bound, bound)

    def directions(self, g: np.ndarray, roll) -> list:
        """Search directions (N, m): the quasi-Newton ``-B g`` on the controls not pushed against their
        bound (if ``B`` exists and it descends), then the gradient step ``-alpha g / h``. Updates ``B`` by
        BFGS from the last cycle's controls and gradients when the mode sequence is unchanged."""
        h = self.learner.scales.curvature
        g_flat, u_flat = g.ravel(), roll.u.ravel()
        if self.previous is not None and np.array_equal(self.previous[2], roll.modes):
            s, y = u_flat - self.previous[0], g_flat - self.previous[1]
            if s @ y > 1e-10 * np.linalg.norm(s) * np.linalg.norm(y):
                if self.inverse_hessian is None:
                    self.inverse_hessian = (s @ y) / (y @ y) * np.eye(len(s))
                rho, I = 1.0 / (s @ y), np.eye(len(s))
                self.inverse_hessian = ((I - rho * np.outer(s, y)) @ self.inverse_hessian @ (I - rho * np.outer(y, s))
                                        + rho * np.outer(s, s))
        else:
            self.inverse_hessian = None
        self.previous = (u_flat, g_flat, roll.modes.copy())
        out = []
        if self.inverse_hessian is not None:
            at_bound = np.abs(self.clip((roll.u - 1e-3 * np.sign(g)).T, roll.u.T).T - roll.u).ravel() < 1e-12
            free = ~at_bound
            quasi_newton = np.zeros_like(g_flat)
            quasi_newton[free] = -self.inverse_hessian[np.ix_(free, free)] @ g_flat[free]
            if quasi_newton @ g_flat < 0:
                out.append(quasi_newton.reshape(roll.u.shape))
        out.append(-self.alpha * g / h)
        return out

    def fit_actors(self, w, roll, U, G, d: np.ndarray, step: float) -> None:
        """Actors fitted to the moved control sequence at its new states and to the one-step targets elsewhere."""
        learner = self.learner
        p = learner.problem
        u_new = self.clip((roll.u + step * d).T, roll.u.T).T
        x_new = p.simulate(roll.modes, u_new)
        for nu in range(p.n_modes):
            used = roll.modes - 1 == nu
            X = roll.x[:-1].T.copy()
            target = self.clip(U[:, nu] - step * self.alpha * G[:, nu] / learner.scales.curvature, U[:, nu])
            X[:, used], target[:, used] = x_new[:-1][used].T, u_new[used].T
            w.actor[:, nu], _ = levenberg_marquardt(self.actor_fit, w.actor[:, nu], X, learner.k,
                                                    target / self.u_norm[:, None])

    def rollout_with_modes(self, w, modes) -> tuple:
        """States, previous-mode one-hots and labels of the actors run with the given 1-based ``modes``."""
        p = self.learner.problem
        E = p.n_modes
        X, XI, labels = np.empty((p.n_states, p.N)), np.zeros((E, p.N)), np.zeros((E, p.N))
        x, xi = np.asarray(p.x0, dtype=float), 0
        for k, mode in enumerate(modes):
            nu = int(mode) - 1
            X[:, k], XI[xi, k], labels[nu, k] = x, 1.0, 1.0
            u = np.asarray(self.learner.nets.actor(x, k, w.actor[:, nu])).ravel()
            x, xi = p.step(nu + 1, x, u), nu
        return X, XI, labels

    def mode_candidates(self, w, roll):
        """The discrete actors tried with new actors: refitted to the Hamiltonian minimisers (6.11)
        (Appendix B), the previous ``NN_a``, and refitted to the current modes along the new states.
        Yields ``(rollout, fit accuracy)`` with ``w.mode`` set accordingly."""
        learner = self.learner
        previous = w.mode.copy()
        accuracy = learner.fit_mode_actor(w, *learner.greedy_labels(w))
        yield learner.simulate(w), accuracy
        w.mode = previous.copy()
        yield learner.simulate(w), float("nan")
        accuracy = learner.fit_mode_actor(w, *self.rollout_with_modes(w, roll.modes))
        yield learner.simulate(w), accuracy

    def step(self, w, roll) -> tuple:
        """The descent step: ``(rollout, residual, accuracy, proposal)``; ``proposal`` is the first try's
        Hamiltonian candidate ``(weights, rollout)`` when it changed the mode sequence, else None."""
        residual = self.adapt_critic(w, roll)
        U, G = self.control_gradients(w, roll)
        g = np.stack([G[:, mode - 1, k] for k, mode in enumerate(roll.modes)])  # (N, m) on the modes used
        start, proposal = w.copy(), None
        for d in self.directions(g, roll):
            step = 1.0
            for _ in range(self.max_backtracks + 1):
                self.fit_actors(w, roll, U, G, d, step)
                for i, (candidate, accuracy) in enumerate(self.mode_candidates(w, roll)):
                    if i == 0 and proposal is None and not np.array_equal(candidate.modes, roll.modes):
                        proposal = (w.copy(), candidate)
                    if candidate.cost < roll.cost:
                        self.steps.append(step)
                        return candidate, residual, accuracy, proposal
                w.actor, w.mode = start.actor.copy(), start.mode.copy()
                step /= 2
            self.inverse_hessian = None  # the secant model failed: restart it from the gradient step
        self.steps.append(0.0)
        return roll, residual, float("nan"), proposal

    def explore(self, proposal, cost: float):
        """Adapt the actors to a proposed mode sequence for ``explore_cycles`` descent cycles (their own
        secant model, no further exploration); returns ``(weights, rollout)`` if that beats ``cost``."""
        w, roll = proposal[0].copy(), proposal[1]
        self.explored.add(tuple(roll.modes))
        branch = DescentCycle(self.learner, self.alpha, self.max_backtracks, self.saturation, explore_cycles=0)
        for _ in range(self.explore_cycles):
            roll, _, _, _ = branch.step(w, roll)
        return (w, roll) if roll.cost < cost else None

    def __call__(self, w, roll) -> tuple:
        new, residual, accuracy, proposal = self.step(w, roll)
        stalled = roll.cost - new.cost <= self.explore_below * abs(roll.cost)
        if stalled and proposal is not None and tuple(proposal[1].modes) not in self.explored and self.explore_cycles:
            found = self.explore(proposal, new.cost)
            if found is not None:
                branch_w, new = found
                w.critic, w.actor, w.mode = branch_w.critic, branch_w.actor, branch_w.mode
                self.inverse_hessian, self.previous, accuracy = None, None, float("nan")
        return new, residual, accuracy




INITIALISATIONS = ("6.21", "lqr", "zero", "constant")
CRITIC_TARGETS = ("bootstrap", "backward")
OPTIMISERS = ("gd", "adam")
CYCLES = ("appendix-b", "descent")
CRITIC_WEIGHTINGS = ("absolute", "relative")
ANCHORS = ("none", "origin", "auto")


@dataclass(frozen=True)
class ADPOptions:
    """Settings of hybrid ADP.

    The defaults keep the settings stated in Section 6.3 (critic 2 x 30 and actors 2 x 10
    tanh units, rates 5e-2, T = 400 and M = 100 iterations per cycle, init (6.21)) and
    change four choices the print leaves open or that fail on the chapter-6 example
    (``docs/deviations.md``): the critic target is the exact solution of (6.23), steps are
    Adam steps, the critic loss is relative and the networks are anchored at the origin
    of a regulator. ``preset("dissertation")`` is Appendix B as printed.

    Attributes
    ----------
    critic_hidden, actor_hidden, mode_hidden : tuple of int
        Hidden widths (tanh) of ``NN_lambda``, ``NN_c`` and ``NN_a``.
    eta, epsilon : float
        Critic and actor learning rates (relative to the fixed scalings of
        :class:`sensorplan.solvers.switched.adp.functions.Scales`).
    T, M : int
        Critic and actor iterations per cycle.
    max_cycles : int
    tol : float
        Stop when the relative cost change is below ``tol`` and the modes repeat.
    init : {"6.21", "lqr", "zero", "constant"}
        Actor initialisation: the dissertation's (6.21), per-mode LQR gains
        (python-control ``dlqr``, LQ problems only), zero control, or the constant
        control ``init_control`` in every mode.
    init_control : tuple of float
        The control (m,) of ``init="constant"``, inside the bounds ``u_max``.
    share_costate : bool
        Train every critic at every visited state (by (6.10) the costate does not
        depend on the mode); False trains ``NN_lambda^xi`` only where ``xi(k) = xi``.
    n_init_samples : int
        Random states used to fit the initial networks.
    classifier_iterations : int
        Adam iterations of each supervised fit of ``NN_a``.
    critic_target : {"bootstrap", "backward"}
        ``"bootstrap"`` (Appendix B.1): the DHP target (6.7) uses the current critic at
        ``x(k+1)``, recomputed every iteration; ``"backward"``: the target is the exact
        solution of the linear system (6.23) along the trajectory, the ``T >> 1`` limit
        of Lemma 1.
    n_rollouts : int
        Simulated trajectories per cycle the critic and actors learn from: the one
        from ``x0`` and ``n_rollouts - 1`` from perturbed initial states.
    exploration : float
        Relative standard deviation of those initial perturbations.
    optimiser : {"gd", "adam"}
        ``"gd"``: ``Delta w = -rate * gradient`` as (6.13)-(6.14); ``"adam"``: Adam steps of
        size ``rate`` on the same gradients.
    jit : bool
        JIT-compile the critic and actor updates (C compiler; faster cycles, slower start).
    cycle : {"appendix-b", "descent"}
        ``"appendix-b"``: the cycle of Appendix B (``T`` critic and ``M`` actor iterations);
        ``"descent"``: :class:`sensorplan.solvers.switched.adp.descent.DescentCycle`, the same networks
        fitted by Levenberg-Marquardt, quasi-Newton steps on the (6.13) gradients, accepted
        only if the simulated cost (6.17) decreases (Lemma 3); ``T``, ``M``, ``eta``,
        ``epsilon``, ``critic_target``, ``optimiser`` and ``critic_weighting`` are then unused.
    descent_step : float
        ``alpha`` of the descent cycle (first and off-mode steps ``-alpha g / h``).
    critic_weighting : {"absolute", "relative"}
        Weights of the samples in the critic loss: ``"absolute"`` (B.1) or ``"relative"``
        (``1 / |lambda_target(k)|^2``, see :meth:`HybridADP.sample_weights`).
    anchor : {"none", "origin", "auto"}
        ``"origin"``: critic and actor networks output exactly 0 at ``x = 0`` (their value at
        ``(0, k)`` is subtracted); ``"auto"``: so when the origin is an equilibrium of every mode
        with zero cost gradients (:func:`sensorplan.solvers.switched.adp.functions.origin_is_equilibrium`).
    """

    critic_hidden: tuple = (30, 30)
    actor_hidden: tuple = (10, 10)
    mode_hidden: tuple = (10, 10)
    eta: float = 5e-2
    epsilon: float = 5e-2
    T: int = 400
    M: int = 100
    max_cycles: int = 10
    tol: float = 1e-5
    init: str = "6.21"
    init_control: tuple = ()
    share_costate: bool = True
    n_init_samples: int = 200
    classifier_iterations: int = 300
    init_iterations: int = 500
    jit: bool = False
    critic_target: str = "backward"
    n_rollouts: int = 1
    exploration: float = 0.2
    optimiser: str = "adam"
    critic_weighting: str = "relative"
    anchor: str = "auto"
    cycle: str = "appendix-b"
    descent_step: float = 0.1

    def __post_init__(self):
        if self.cycle not in CYCLES:
            raise InputError("cycle", f"expected one of {CYCLES}, got {self.cycle!r}")
        if self.cycle == "descent" and self.n_rollouts != 1:
            raise InputError("n_rollouts", "the descent cycle learns from the one trajectory from x0")
        if self.init not in INITIALISATIONS:
            raise InputError("init", f"expected one of {INITIALISATIONS}, got {self.init!r}")
        if self.critic_target not in CRITIC_TARGETS:
            raise InputError("critic_target", f"expected one of {CRITIC_TARGETS}, got {self.critic_target!r}")
        if self.critic_weighting not in CRITIC_WEIGHTINGS:
            raise InputError("critic_weighting", f"expected one of {CRITIC_WEIGHTINGS}, got {self.critic_weighting!r}")
        if self.anchor not in ANCHORS:
            raise InputError("anchor", f"expected one of {ANCHORS}, got {self.anchor!r}")
        if self.optimiser not in OPTIMISERS:
            raise InputError("optimiser", f"expected one of {OPTIMISERS}, got {self.optimiser!r}")
        for name in ("eta", "epsilon"):
            if not getattr(self, name) > 0:
                raise InputError(name, "learning rate must be positive")
        for name in ("T", "M", "max_cycles", "n_init_samples", "n_rollouts"):
            if int(getattr(self, name)) < (0 if name in ("T", "M") else 1):
                raise InputError(name, "must be a positive integer")


#: Named settings. ``"default"``: the defaults of :class:`ADPOptions`. ``"dissertation"``: Section 6.3 /
#: Appendix B as printed (bootstrapped DHP target recomputed every iteration, plain gradient steps,
#: absolute critic loss, plain networks). ``"backward-adam"``: the earlier variant (exact (6.23) target,
#: Adam, critic rate 1e-2, ``M = 400``, absolute loss, plain networks). ``"descent"``: the descent cycle
#: of :mod:`sensorplan.solvers.switched.adp.descent` (the one that converges on the nonlinear switched sensor).
PRESETS = {
    "default": {},
    "dissertation": {"critic_target": "bootstrap", "optimiser": "gd", "critic_weighting": "absolute",
                     "anchor": "none"},
    "backward-adam": {"critic_target": "backward", "optimiser": "adam", "eta": 1e-2, "epsilon": 5e-2, "M": 400,
                      "critic_weighting": "absolute", "anchor": "none"},
    "descent": {"cycle": "descent", "max_cycles": 40, "anchor": "none"},
}


def preset(name: str, **changes) -> ADPOptions:
    """``ADPOptions`` of a named preset (see :data:`PRESETS`), with ``changes`` applied on top."""
    if name not in PRESETS:
        raise InputError("preset", f"expected one of {sorted(PRESETS)}, got {name!r}")
    return ADPOptions(**{**PRESETS[name], **changes})


@dataclass
class Weights:
    """Flat weight vectors: critics ``(n_l, E)``, actors ``(n_c, E)``, discrete actor ``(n_a,)``."""

    critic: np.ndarray
    actor: np.ndarray
    mode: np.ndarray

    def copy(self) -> Weights:
        return Weights(self.critic.copy(), self.actor.copy(), self.mode.copy())


@dataclass
class Rollout:
    """A simulated trajectory: 1-based modes (N,), controls (N, m), states (N+1, n), cost."""

    modes: np.ndarray
    u: np.ndarray
    x: np.ndarray
    cost: float


@dataclass
class CycleRecord:
    cycle: int
    cost: float
    modes: list
    critic_residual: float
    mode_fit_accuracy: float

    def as_dict(self) -> dict:
        """JSON-ready (NaN, for the initial policy's residual and accuracy, becomes None)."""
        finite = lambda v: float(v) if np.isfinite(v) else None
        return {"cycle": self.cycle, "cost": finite(self.cost), "modes": self.modes,
                "critic_residual": finite(self.critic_residual),
                "mode_fit_accuracy": finite(self.mode_fit_accuracy)}


@dataclass
class ADPResult:
    """Outcome of :func:`hybrid_adp`: the best policy's rollout and weights, and the per-cycle history.

    ``rollout`` and ``weights`` are those of the cheapest policy (6.1) of all cycles (the
    initial one included); ``history[-1]`` is the last cycle's policy, which is the best one
    only if the cost never rose.
    """

    rollout: Rollout
    history: list = field(default_factory=list)
    trajectories: list = field(default_factory=list)
    status: str = "max_cycles"
    weights: Weights | None = None

    @property
    def cycles(self) -> int:
        return len(self.history) - 1


class HybridADP:
    """The learner: networks, their CasADi update functions and the cycle of Appendix B."""

    def __init__(self, problem: ModeFunctions, options: ADPOptions, scales: Scales, seed: int = 0):
        self.problem, self.options, self.scales = problem, options, scales
        self.anchored = options.anchor == "origin" or (options.anchor == "auto" and origin_is_equilibrium(problem))
        self.nets = network_functions(problem, scales, options.critic_hidden, options.actor_hidden,
                                          options.mode_hidden, self.anchored)
        N, R = problem.N, options.n_rollouts
        self.n_samples = N * R
        self.terminal_gradient = terminal_gradient(problem)
        self.hamiltonian = hamiltonian_function(problem, self.nets)
        self.policy_step = policy_step_function(problem, self.nets)
        self.classifier = classifier_function(self.nets, problem.n_states, problem.n_modes, N)
        self.k = np.arange(N, dtype=float).reshape(1, N)
        self.last = (np.arange(N) == N - 1).astype(float).reshape(1, N)
        self.k_all, self.last_all = np.tile(self.k, R), np.tile(self.last, R)
        self.rng = np.random.default_rng(seed)

    # the functions of the Appendix-B cycle only, built on first use (the descent cycle needs none of them)
    @cached_property
    def dhp_terms(self):
        return dhp_terms_function(self.problem, self.nets).map(self.n_samples, "serial")

    @cached_property
    def critic_targets(self):
        return critic_target_function(self.problem, self.nets, self.n_samples)

    @cached_property
    def critic_gradient(self):
        return critic_gradient_function(self.problem, self.nets, self.scales, self.n_samples, self.options.jit)

    @cached_property
    def actor_gradient(self):
        return actor_gradient_function(self.problem, self.nets, self.scales, self.n_samples, self.options.jit)

    def training_rollouts(self, w: Weights, roll: Rollout) -> list:
        """The rollout from ``x0`` and ``n_rollouts - 1`` from ``x0 + delta``, ``delta ~ N(0, diag(sigma s)^2)``
        with ``s`` the problem's ``state_box`` (default ``|x0|``; each at least a tenth of the largest)."""
        p, sigma = self.problem, self.options.exploration
        base = p.state_box if p.state_box is not None else np.abs(p.x0)
        spread = sigma * np.maximum(base, 0.1 * max(np.max(base), 1e-9))
        return [roll] + [self.simulate(w, p.x0 + spread * self.rng.standard_normal(p.n_states))
                         for _ in range(self.options.n_rollouts - 1)]

    # -- simulation ---------------------------------------------------------------------------
    def simulate(self, w: Weights, x0=None) -> Rollout:
        """Run the policy ``pi = {NN_a, NN_c^1..E}`` from ``x0``; the initial mode is 1 (xi_0)."""
        p = self.problem
        E = p.n_modes
        x = np.empty((p.N + 1, p.n_states))
        u = np.empty((p.N, p.n_controls))
        modes = np.empty(p.N, dtype=int)
        x[0] = p.x0 if x0 is None else x0
        xi = 0
        for k in range(p.N):
            logits, U, X_next = self.policy_step(x[k], np.eye(E)[xi], k, w.actor, w.mode)
            nu = int(np.argmax(np.asarray(logits).ravel()))
            modes[k], u[k], x[k + 1] = nu + 1, np.asarray(U)[:, nu], np.asarray(X_next)[:, nu]
            xi = nu
        if not np.all(np.isfinite(x)):
            return Rollout(modes, u, x, float("inf"))
        return Rollout(modes, u, x, p.cost(modes, u))

    # -- critic adaptation (B.1) -----------------------------------------------------------------
    def critic_inputs(self, w: Weights, rolls: list):
        """States, next states, next modes, DHP terms b, A and masks stacked over the rollouts."""
        E = self.problem.n_modes
        X = np.hstack([r.x[:-1].T for r in rolls])
        X_next = np.hstack([r.x[1:].T for r in rolls])
        nu = np.concatenate([r.modes - 1 for r in rolls])
        b_all, A_all = (np.asarray(v) for v in self.dhp_terms(X, self.k_all, w.actor))
        cols = nu + np.arange(len(nu)) * E  # the map stacks (n, E) blocks side by side
        b, A = b_all[:, cols], A_all[:, cols]
        if self.options.share_costate:
            mask = np.ones((E, len(nu)))
        else:
            xi = np.concatenate([np.concatenate([[0], r.modes[:-1] - 1]) for r in rolls])
            mask = np.eye(E)[xi].T
        return X, X_next, np.eye(E)[nu].T, b, A, mask

    def backward_costates(self, b: np.ndarray, A: np.ndarray, x_N: np.ndarray) -> np.ndarray:
        """Exact solution (n, N) of the linear recurrence (6.23) ``lambda(k) = b(k) + A(k)' lambda(k+1)``."""
        n, N = self.problem.n_states, self.problem.N
        lam = np.asarray(self.terminal_gradient(x_N)).ravel()
        out = np.empty((n, N))
        for k in range(N - 1, -1, -1):
            lam = b[:, k] + A[:, k].reshape(n, n, order="F").T @ lam
            out[:, k] = lam
        return out

    def adapt_critic(self, w: Weights, rolls: list) -> float:
        """``T`` critic iterations (B.1) on the states of ``rolls``; returns the final RMS scaled residual."""
        N = self.problem.N
        X, X_next, next_mode, b, A, mask = self.critic_inputs(w, rolls)
        if self.options.critic_target == "backward":
            targets = np.hstack([self.backward_costates(b[:, i * N:(i + 1) * N], A[:, i * N:(i + 1) * N], r.x[-1])
                                 for i, r in enumerate(rolls)])
        optimiser = make_optimiser(self.options.optimiser, self.options.eta)
        residual = float("nan")
        for _ in range(self.options.T):
            if self.options.critic_target == "bootstrap":
                targets = self.critic_targets(w.critic, X_next, self.k_all + 1, next_mode, self.last_all, b, A)
            weighted = mask * self.sample_weights(np.asarray(targets))
            g, res = self.critic_gradient(w.critic, X, self.k_all, targets, weighted)
            w.critic, residual = optimiser.step(w.critic, np.asarray(g)), float(res)
        return residual

    def sample_weights(self, targets: np.ndarray) -> np.ndarray:
        """Weights (1, S) of the samples in the critic loss, mean 1.

        ``"absolute"``: all 1. ``"relative"``: ``1 / max(|lambda_target(k)|, 1e-3 max_k |lambda_target|)^2``
        (norms of the ``s_lambda``-scaled targets), so that the loss measures relative costate
        errors: the mode comparison (6.11) at step k resolves value differences of the size of
        ``lambda(k+1)' (x_1(k+1) - x_2(k+1))``, which shrink with the state, whereas an absolute
        loss leaves errors of the size of the largest costates everywhere.
        """
        if self.options.critic_weighting == "absolute":
            return np.ones((1, targets.shape[1]))
        size = np.linalg.norm(targets / self.scales.lambda_scale[:, None], axis=0)
        weights = 1.0 / np.maximum(size, 1e-3 * max(size.max(), 1e-300)) ** 2
        return (weights / weights.mean()).reshape(1, -1)

    # -- actor adaptation (B.2) -------------------------------------------------------------------
    def adapt_actors(self, w: Weights, rolls: list) -> None:
        """``M`` iterations of (6.13) for every mode at the states of ``rolls``."""
        X = np.hstack([r.x[:-1].T for r in rolls])
        optimiser = make_optimiser(self.options.optimiser, self.options.epsilon)
        for _ in range(self.options.M):
            g = self.actor_gradient(w.actor, w.critic, X, self.k_all, self.last_all)
            w.actor = optimiser.step(w.actor, np.asarray(g))

    def greedy_labels(self, w: Weights, x0=None) -> tuple:
        """Forward pass choosing ``nu(k) = argmin_nu H_nu`` (6.11); returns states, previous modes, labels."""
        p = self.problem
        E = p.n_modes
        x = p.x0 if x0 is None else np.asarray(x0, dtype=float)
        X, XI, labels = np.empty((p.n_states, p.N)), np.zeros((E, p.N)), np.zeros((E, p.N))
        xi = 0
        for k in range(p.N):
            H, _, X_next = self.hamiltonian(x, k, w.actor, w.critic, float(k == p.N - 1))
            nu = int(np.argmin(np.asarray(H).ravel()))
            X[:, k], XI[xi, k], labels[nu, k] = x, 1.0, 1.0
            x = np.asarray(X_next)[:, nu]
            xi = nu
        return X, XI, labels

    def fit_mode_actor(self, w: Weights, X, XI, labels) -> float:
        """Supervised learning of ``NN_a`` on the Hamiltonian minimisers; returns the training accuracy."""
        K = self.k
        w.mode = _adam(lambda wa: self.classifier(wa, X, XI, K, labels), w.mode,
                       self.options.classifier_iterations)
        predicted = np.array([np.argmax(np.asarray(self.nets.mode(X[:, k], XI[:, k], k, w.mode)).ravel())
                              for k in range(self.problem.N)])
        return float(np.mean(predicted == np.argmax(labels, axis=0)))

    def cycle(self, w: Weights, roll: Rollout) -> tuple:
        """One cycle: critic (B.1), actors (B.2, (6.13)), discrete actor ((6.11)); returns new rollout."""
        rolls = self.training_rollouts(w, roll)
        residual = self.adapt_critic(w, rolls)
        self.adapt_actors(w, rolls)
        accuracy = self.fit_mode_actor(w, *self.greedy_labels(w))
        return self.simulate(w), residual, accuracy


class GradientDescent:
    """``w <- w - rate * g``: the learning rules (6.13)-(6.14) as printed."""

    def __init__(self, rate: float):
        self.rate = rate

    def step(self, w: np.ndarray, g: np.ndarray) -> np.ndarray:
        return w - self.rate * g


class Adam:
    """Adam (Kingma and Ba 2015) on the same gradients, deterministic; ``rate`` is its step size."""

    def __init__(self, rate: float, beta1: float = 0.9, beta2: float = 0.999):
        self.rate, self.beta1, self.beta2, self.t = rate, beta1, beta2, 0
        self.m = self.v = None

    def step(self, w: np.ndarray, g: np.ndarray) -> np.ndarray:
        if self.m is None:
            self.m, self.v = np.zeros_like(g), np.zeros_like(g)
        self.t += 1
        self.m = self.beta1 * self.m + (1 - self.beta1) * g
        self.v = self.beta2 * self.v + (1 - self.beta2) * g * g
        m_hat = self.m / (1 - self.beta1 ** self.t)
        v_hat = self.v / (1 - self.beta2 ** self.t)
        return w - self.rate * m_hat / (np.sqrt(v_hat) + 1e-8)


def make_optimiser(name: str, rate: float):
    return GradientDescent(rate) if name == "gd" else Adam(rate)


def _adam(loss_and_grad, w0: np.ndarray, iterations: int, rate: float = 1e-2) -> np.ndarray:
    """Minimise a CasADi ``w -> (loss, grad)`` by Adam (Kingma and Ba 2015), deterministic.

    Used only for the supervised fits (initial networks, ``NN_a``). Written by hand
    (see :class:`Adam`) because scipy's L-BFGS calls threaded BLAS on vectors of
    ~1000 weights, which was 30x slower than the fit itself on a shared machine.
    """
    w, optimiser = np.array(w0, dtype=float), Adam(rate)
    for _ in range(iterations):
        w = optimiser.step(w, np.asarray(loss_and_grad(w)[1]).reshape(w.shape))
    return w


# -- initialisation ------------------------------------------------------------------------------
def initial_policy(lq, init: str):
    """Per-mode linear gains ``u = -K_nu x`` of the initial actors, or None for ``"zero"``.

    ``"6.21"``: ``K_nu = (R_nu + B_nu' B_nu)^{-1} B_nu' (I + A_nu)`` as printed;
    ``"lqr"``: the infinite-horizon discrete LQR gain of each mode (python-control ``dlqr``).
    """
    if init in ("zero", "constant"):
        return None
    if lq is None:
        raise InputError("init", f"initialisation {init!r} needs a switched LQ problem")
    gains = []
    for A, B, Q, R in zip(lq.A, lq.B, lq.Q, lq.R):
        if init == "6.21":
            gains.append(np.linalg.solve(R + B.T @ B, B.T @ (np.eye(len(A)) + A)))
        else:
            import control

            gains.append(np.asarray(control.dlqr(A, B, Q, R)[0]))
    return gains


def _scales(problem: ModeFunctions, samples: np.ndarray, gains) -> Scales:
    """Fixed scalings from the problem's functions at the initialisation samples (see Scales)."""
    import casadi as ca

    n, m = problem.n_states, problem.n_controls
    x_scale = np.maximum(np.abs(samples).max(axis=0), 1e-6)
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", m)
    phi = problem.terminal(x)
    phi_x = ca.Function("phi_x", [x], [ca.gradient(phi, x)])
    lam = np.array([np.asarray(phi_x(s)).ravel() for s in samples])
    lambda_scale = np.maximum(np.abs(lam).max(axis=0), 0.1 * max(np.abs(lam).max(), 1e-9))
    if gains is not None:
        us = np.concatenate([samples @ K.T for K in gains])
        u_scale = np.maximum(np.abs(us).max(axis=0), 1e-6)
    else:
        u_scale = np.ones(m) if problem.u_max is None else np.asarray(problem.u_max, dtype=float)
    curv = []
    for nu in range(problem.n_modes):
        f = problem.dynamics[nu](x, u)
        f_u = ca.jacobian(f, u)
        hess = ca.hessian(problem.stage[nu](x, u), u)[0] + f_u.T @ ca.hessian(phi, x)[0] @ f_u
        h_fun = ca.Function("h", [x, u], [hess])
        for s in samples[:50]:
            u0 = np.zeros(m) if gains is None else -gains[nu] @ s
            curv.append(np.linalg.eigvalsh(np.asarray(h_fun(s, u0))).max())
    curvature = float(max(np.mean(curv), 1e-9))
    return Scales(x_scale, lambda_scale, u_scale, curvature)


def _output_bias(problem: ModeFunctions, scales: Scales, control) -> np.ndarray:
    """The actors' output-layer bias (m,) that makes a zero-output-weight actor return ``control``."""
    u = np.asarray(control, dtype=float)
    if u.shape != (problem.n_controls,):
        raise InputError("init_control", f"expected {problem.n_controls} values, got {u.shape}")
    if problem.u_max is None:
        return u / scales.u_scale
    if np.any(np.abs(u) >= problem.u_max):
        raise InputError("init_control", "must lie strictly inside the control bounds u_max")
    return np.arctanh(u / problem.u_max)


def initialise(problem: SwitchedProblem, options: ADPOptions, seed: int) -> tuple:
    """Learner and initial weights.

    The LQ initialisations ``"6.21"`` and ``"lqr"`` need ``problem`` to be a
    :class:`~sensorplan.models.switched.SwitchedLQ`.

    Actors: fitted (Adam, ``init_iterations`` steps) to the linear policy of
    :func:`initial_policy`, or zero output. Critics: fitted (Adam) to the terminal condition
    (6.8) ``lambda = dphi/dx(x)`` at all times, as in Section 6.3. Discrete actor: fitted to the greedy
    Hamiltonian minimiser (6.11) of the initial critic and actors. Random states for
    the fits: uniform in the box ``|x_i| <= problem.state_box_i`` (default ``1.2 |x0_i|``,
    each at least a tenth of the largest) and uniform ``k``.
    """
    import casadi as ca

    rng = np.random.default_rng(seed)
    gains = initial_policy(problem if isinstance(problem, SwitchedLQ) else None, options.init)
    functions = mode_functions(problem)  # every function built once; the learner evaluates these
    n, E, S = functions.n_states, functions.n_modes, options.n_init_samples
    box = functions.state_box if functions.state_box is not None else 1.2 * np.abs(functions.x0)
    box = np.maximum(box, 0.1 * max(np.max(box), 1e-9))
    samples = rng.uniform(-box, box, size=(S, n))
    times = rng.integers(0, functions.N, size=S).astype(float)
    learner = HybridADP(functions, options, _scales(functions, samples, gains), seed)
    nets = learner.nets
    if options.init == "constant":
        if learner.anchored:
            raise InputError("init", "a constant initial control needs anchor='none' (anchored actors are 0 at x = 0)")
        bias = _output_bias(functions, learner.scales, options.init_control)

    w = Weights(np.column_stack([nets.critic_net.initial_weights(rng) for _ in range(E)]),
                np.column_stack([nets.actor_net.initial_weights(rng, 0.0 if gains is None else 1.0)
                                 for _ in range(E)]),
                nets.mode_net.initial_weights(rng))
    XS, KS = samples.T, times.reshape(1, S)
    if gains is not None:
        fit = regression_function(nets.actor, nets.actor_net.n_weights, [n, 1], functions.n_controls,
                                      learner.scales.u_scale, S)
        for nu in range(E):
            target = -(gains[nu] @ XS)
            w.actor[:, nu] = _adam(lambda wc: fit(wc, XS, KS, target), w.actor[:, nu], options.init_iterations)
    x = ca.SX.sym("x", n)
    phi_x = ca.Function("phi_x", [x], [ca.gradient(functions.terminal(x), x)]).map(S)
    lam_target = np.asarray(phi_x(XS))
    fit = regression_function(nets.critic, nets.critic_net.n_weights, [n, 1], n, learner.scales.lambda_scale, S)
    critic0 = _adam(lambda wl: fit(wl, XS, KS, lam_target), w.critic[:, 0], options.init_iterations)
    w.critic = np.column_stack([critic0] * E)  # every critic starts from the same fit of (6.8)
    if options.init == "constant":
        w.actor[-functions.n_controls:, :] = bias[:, None]
    learner.fit_mode_actor(w, *learner.greedy_labels(w))
    return learner, w


def hybrid_adp(problem: SwitchedProblem, options: ADPOptions = ADPOptions(), seed: int = 0,
               keep_trajectories: bool = False) -> ADPResult:
    """Run hybrid ADP cycles until the cost settles or ``options.max_cycles``.

    Parameters
    ----------
    problem : sensorplan.models.switched.SwitchedProblem
        A :class:`~sensorplan.models.switched.SwitchedLQ` for the LQ initialisations
        ``"6.21"`` and ``"lqr"``.
    options : ADPOptions
    seed : int
        Seeds the initial weights and the initialisation samples; same seed, same result.
    keep_trajectories : bool
        Keep the rollout of every cycle (for Fig. 6.4).

    Returns
    -------
    ADPResult
        ``rollout`` and ``weights``: the best policy found (lowest cost (6.1) over the
        cycles, never a diverged one). ``history[l]`` is cycle ``l`` (0 = the initial policy): cost (6.1) re-simulated
        from ``x0``, 1-based modes, critic residual (RMS of the scaled DHP residual at the
        end of the critic phase, weighted by :meth:`HybridADP.sample_weights`: relative with
        the defaults) and the discrete actor's training accuracy.
    """
    learner, w = initialise(problem, options, seed)
    roll = learner.simulate(w)
    history = [CycleRecord(0, roll.cost, roll.modes.tolist(), float("nan"), float("nan"))]
    trajectories = [roll] if keep_trajectories else []
    best = (roll, w.copy())
    status = "max_cycles"
    step = learner.cycle
    if options.cycle == "descent":
        step = DescentCycle(learner, options.descent_step)
    for cycle in range(1, options.max_cycles + 1):
        previous = roll
        roll, residual, accuracy = step(w, roll)
        history.append(CycleRecord(cycle, roll.cost, roll.modes.tolist(), residual, accuracy))
        if keep_trajectories:
            trajectories.append(roll)
        if not np.isfinite(roll.cost) or not np.all(np.isfinite(w.critic)) or roll.cost > 1e6 * history[0].cost:
            status = "diverged"
            break
        if roll.cost < best[0].cost:
            best = (roll, w.copy())
        if (abs(roll.cost - previous.cost) <= options.tol * abs(previous.cost)
                and np.array_equal(roll.modes, previous.modes)):
            status = "converged"
            break
    return ADPResult(best[0], history, trajectories, status, best[1])


def solve_switched_lq_adp(lq: SwitchedLQ, options: ADPOptions = ADPOptions(), seed: int = 0) -> ADPResult:
    """Hybrid ADP on a :class:`sensorplan.models.switched.SwitchedLQ` problem (6.15)-(6.17)."""
    if not isinstance(lq, SwitchedLQ):
        raise InputError("problem", f"expected a SwitchedLQ, got {type(lq).__name__}")
    return hybrid_adp(lq, options, seed)
