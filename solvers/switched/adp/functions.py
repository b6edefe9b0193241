"""The CasADi functions of one hybrid ADP cycle (Section 6.2, Appendix B).

Every derivative of the learning rules comes from CasADi AD of the problem's
functions ``f_nu``, ``L_nu``, ``phi`` and of the networks. Each update is one
SX-expanded per-sample function, mapped over the trajectory with the sample
contributions summed (``Function.map`` with ``reduce_out``), so that one
iteration of (6.13) or of the critic rule is one function call.

Notation (column vectors): ``lambda(k) = dV/dx(k)``; the DHP recurrence (6.7)
reads ``lambda(k) = L_x + c_x' L_u + (f_x + f_u c_x)' lambda(k+1)`` with the
boundary condition (6.8) ``lambda(N) = dphi/dx(x(N))``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.ocp import codegen
from sensorplan.solvers.switched.adp.networks import MLP
from sensorplan.solvers.switched.adp.problem import ModeFunctions

# Gauss-Legendre nodes and weights on [0, 1]; 3 points integrate polynomials of degree 5 exactly.
_GL_NODES = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0


def mapped(sample: ca.Function, n: int, reduce_in: list, reduce_out: list, jit: bool) -> ca.Function:
    """``sample.map("map", "serial", n, reduce_in, reduce_out)``, generated to C and compiled if ``jit``: same bits.

    Compiled through :func:`sensorplan.ocp.codegen.constants_as_input`: the scales baked into the per-seed
    functions are read from an input of the compiled code (passed once per call of the map), so one
    library, cached on disk, serves every seed.
    """
    if jit and sample.is_a("SXFunction"):
        template, values = codegen.constants_as_input(sample)
        library = codegen.compiled(template, MAX_COMPILED_INSTRUCTIONS, COMPILER_FLAGS)
        if library is not template:
            loop = library.map("map", "serial", n, [*reduce_in, sample.n_in()], reduce_out)
            args = loop.mx_in()[:-1]
            return ca.Function(f"map{n}_{sample.name()}", args, loop.call([*args, ca.DM(values)]))
    return sample.map("map", "serial", n, reduce_in, reduce_out)


#: -O2 and the machine's own instruction set (``codegen.NATIVE``): faster than -O1 on the critic update
#: (evaluated ~4000 times per run), compiled once per machine; still bit for bit the virtual machine.
COMPILER_FLAGS = ("-O2", codegen.NATIVE, "-shared", "-fPIC", "-ffp-contract=off")
#: Largest per-sample function compiled (the critic fit of the sensor has ~16 000 instructions, ~10 s of gcc).
MAX_COMPILED_INSTRUCTIONS = 40_000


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

    def vector(self, problem: ModeFunctions) -> np.ndarray:
        """The input ``s`` of every function built here: ``[x_scale (n), lambda_scale (n), u_scale (m),
        1 / lambda_scale (n), actor weight]``, the weight ``1 / (h mean(u_norm^2))`` of (6.13) with ``u_norm``
        the actor's output scale (``u_scale``, or ``u_max`` for bounded controls)."""
        u_norm = self.u_scale if problem.u_max is None else problem.u_max
        weight = 1.0 / (self.curvature * float(np.mean(np.square(u_norm))))
        return np.concatenate([self.x_scale, self.lambda_scale, self.u_scale, 1.0 / self.lambda_scale, [weight]])


def scale_symbols(problem: ModeFunctions):
    """``s`` (SX, the layout of :meth:`Scales.vector`) and its parts ``x_scale, lambda_scale, u_scale,
    inverse lambda_scale, actor weight``."""
    n, m = problem.n_states, problem.n_controls
    s = ca.SX.sym("s", 3 * n + m + 1)
    return s, s[:n], s[n:2 * n], s[2 * n:2 * n + m], s[2 * n + m:3 * n + m], s[3 * n + m]


@dataclass(frozen=True)
class NetworkFunctions:
    """Scaled networks as functions of (state, time index, weights, scales ``s`` of :meth:`Scales.vector`).

    critic : ``(x, k, w_lambda, s) -> lambda`` (n,), one critic per mode (same structure)
    critic_offset : ``(k, w_lambda) -> NN_lambda(0, k)`` (n,), the raw output an anchored critic subtracts
    shifted_critic : ``(x, k, w_lambda, offset, s) -> lambda`` with that output given: the same operations
        as ``critic`` of anchored networks once ``offset = critic_offset(k, w_lambda)``
    actor : ``(x, k, w_c, s) -> u`` (m,), one actor per mode
    mode : ``(x, xi_onehot, k, w_a, s) -> logits`` (E,), the discrete actor ``NN_a``
    """

    critic_net: MLP
    actor_net: MLP
    mode_net: MLP
    critic: ca.Function
    actor: ca.Function
    mode: ca.Function
    anchored: bool
    critic_offset: ca.Function
    shifted_critic: ca.Function


def network_functions(problem: ModeFunctions, critic_hidden, actor_hidden, mode_hidden,
                      anchored: bool = False) -> NetworkFunctions:
    """The scaled networks; ``anchored``: critic and actor outputs minus their value at ``x = 0`` (same k),
    so that ``lambda(0, k) = 0`` and ``c(0, k) = 0`` hold exactly (regulators, see :func:`origin_is_equilibrium`)."""
    n, m, E, N = problem.n_states, problem.n_controls, problem.n_modes, problem.N
    critic_net = MLP(n + 1, n, tuple(critic_hidden), "critic")
    actor_net = MLP(n + 1, m, tuple(actor_hidden), "actor")
    mode_net = MLP(n + E + 1, E, tuple(mode_hidden), "mode_actor")
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    xi = ca.SX.sym("xi", E)
    s, x_scale, lambda_scale, u_scale, _, _ = scale_symbols(problem)
    z = ca.vertcat(x / x_scale, k / N)
    wl = ca.SX.sym("w_lambda", critic_net.n_weights)
    wc = ca.SX.sym("w_c", actor_net.n_weights)
    wa = ca.SX.sym("w_a", mode_net.n_weights)
    z0 = ca.vertcat(ca.DM.zeros(n), k / N)
    offset = critic_net.expression(z0, wl)
    lam = lambda_scale * (critic_net.expression(z, wl) - (offset if anchored else 0))
    given = ca.SX.sym("offset", n)
    shifted = lambda_scale * (critic_net.expression(z, wl) - given)
    raw_u = actor_net.expression(z, wc) - (actor_net.expression(z0, wc) if anchored else 0)
    if problem.u_max is None:
        u = u_scale * raw_u
    else:
        u = ca.DM(problem.u_max) * ca.tanh(raw_u)
    logits = mode_net.expression(ca.vertcat(z[:n], xi, z[n]), wa)
    return NetworkFunctions(
        critic_net, actor_net, mode_net,
        ca.Function("critic", [x, k, wl, s], [lam], ["x", "k", "w", "s"], ["lambda"]),
        ca.Function("actor", [x, k, wc, s], [u], ["x", "k", "w", "s"], ["u"]),
        ca.Function("mode_actor", [x, xi, k, wa, s], [logits], ["x", "xi", "k", "w", "s"], ["logits"]),
        anchored,
        ca.Function("critic_offset", [k, wl], [offset], ["k", "w"], ["offset"]),
        ca.Function("shifted_critic", [x, k, wl, given, s], [shifted], ["x", "k", "w", "offset", "s"], ["lambda"]),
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


def _next_costate(problem, nets, x_next, k_next, w_lambda, last, s):
    """lambda(k+1) from the critic, or dphi/dx at k+1 = N (boundary condition (6.8))."""
    return ca.if_else(last, terminal_gradient(problem)(x_next), nets.critic(x_next, k_next, w_lambda, s))


def terminal_gradient(problem: ModeFunctions) -> ca.Function:
    """``x -> dphi/dx (n,)``, the boundary condition (6.8), by AD."""
    x = ca.SX.sym("x", problem.n_states)
    return ca.Function("phi_x", [x], [ca.gradient(problem.terminal(x), x)])


def dhp_terms_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray) -> ca.Function:
    """``(x, k, W_c (n_c, E)) -> b (n, E), A (n*n, E)``: (6.7) as ``lambda = b + A' lambda(k+1)``.

    For each mode nu: ``b = L_x + c_x' L_u`` and ``A = f_x + f_u c_x`` (column-major),
    with ``c = NN_c^nu`` and every Jacobian from AD. The scales (``s`` of :meth:`Scales.vector`) are
    constants here: AD in ``x`` through ``x / x_scale`` then multiplies by the folded ``1 / x_scale``.
    """
    n, E = problem.n_states, problem.n_modes
    x = ca.SX.sym("x", n)
    k = ca.SX.sym("k")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    s = ca.DM(scales)
    bs, As = [], []
    for nu in range(E):
        u = nets.actor(x, k, Wc[:, nu], s)
        # AD of L(x, c(x)) and f(x, c(x)) in x gives the total derivatives L_x + c_x' L_u, f_x + f_u c_x
        bs.append(ca.gradient(problem.stage[nu](x, u), x))
        As.append(ca.reshape(ca.jacobian(problem.dynamics[nu](x, u), x), n * n, 1))
    return ca.Function("dhp_terms", [x, k, Wc], [ca.horzcat(*bs), ca.horzcat(*As)],
                       ["x", "k", "W_c"], ["b", "A"]).expand()


def critic_target_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray,
                           N_samples: int, jit: bool = False) -> ca.Function:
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
    s = ca.DM(scales)
    lam_next = sum(next_mode[e] * _next_costate(problem, nets, x_next, k_next, Wl[:, e], last, s) for e in range(E))
    target = b + ca.reshape(A, n, n).T @ lam_next
    sample = ca.Function("critic_target", [Wl, x_next, k_next, next_mode, last, b, A], [target]).expand()
    return mapped(sample, N_samples, [0], [], jit)


def critic_gradient_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray, N_samples: int,
                             jit: bool = False, n_critics: int | None = None) -> ca.Function:
    """``(W_lambda, X, K, targets, mask (E, S)) -> (gradient (n_l, E), rms residual)``.

    The critic loss ``1/(2S) sum_k sum_xi mask_xi(k) |(lambda^xi(x(k), k) - target(k)) / s_lambda|^2``
    (targets held fixed) and its gradient by AD; the residual is the RMS of the
    scaled differences over the masked terms. The scales ``s`` (:meth:`Scales.vector`) are constants
    (see :func:`dhp_terms_function`). ``n_critics`` (default E) critics of the same network: 1 evaluates
    one critic whose weights and mask stand for all E when they are equal (the terms of the loss are
    separate, so its gradient is each column's, and the sums of the residual are halved exactly).
    """
    n = problem.n_states
    E = problem.n_modes if n_critics is None else n_critics
    nl = nets.critic_net.n_weights
    Wl = ca.SX.sym("W", nl, E)
    x, k = ca.SX.sym("x", n), ca.SX.sym("k")
    target, mask = ca.SX.sym("target", n), ca.SX.sym("mask", E)
    s = ca.DM(scales)
    inv_scale = s[2 * n + problem.n_controls:3 * n + problem.n_controls]
    loss = sum(0.5 * mask[e] * ca.sumsqr((nets.critic(x, k, Wl[:, e], s) - target) * inv_scale) for e in range(E))
    grad = ca.reshape(ca.gradient(loss, ca.vec(Wl)), nl, E)
    sample = ca.Function("critic_sample", [Wl, x, k, target, mask], [grad, 2 * loss]).expand()
    summed = mapped(sample, N_samples, [0], [0, 1], jit)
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


def critic_offsets_function(problem: ModeFunctions, nets: NetworkFunctions, N_samples: int) -> ca.Function:
    """``(W_lambda (n_l, E), K (1, S)) -> offsets (n, E S)``: each critic's ``critic_offset`` at ``k + 1``, the
    part of an anchored critic at the next step that does not depend on the state (fixed while the actors
    learn), one ``(n, E)`` block per sample; zeros for networks that are not anchored."""
    n, E = problem.n_states, problem.n_modes
    Wl = ca.SX.sym("W_lambda", nets.critic_net.n_weights, E)
    k = ca.SX.sym("k")
    offsets = [nets.critic_offset(k + 1, Wl[:, e]) if nets.anchored else ca.SX.zeros(n) for e in range(E)]
    sample = ca.Function("critic_offsets", [Wl, k], [ca.horzcat(*offsets)]).expand()
    return sample.map("map", "serial", N_samples, [0], [])


def actor_gradient_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray, N_samples: int,
                            jit: bool = False) -> ca.Function:
    """The direction of the actor rule (6.13) for every mode over the trajectory (B.2).

    ``(W_c, W_lambda, X, K, last, offsets) -> gradient (n_c, E)`` (the scales ``s`` of :meth:`Scales.vector` are
    constants; ``offsets`` from :func:`critic_offsets_function`, so that an anchored critic's state-free part is
    evaluated once per actor phase, not once per iteration),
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
    offsets = ca.SX.sym("offsets", n, E)
    s = ca.DM(scales)
    weight = float(scales[-1])
    obj = 0
    for nu in range(E):
        u_fixed = nets.actor(x, k, Wct[:, nu], s)
        x_next = problem.dynamics[nu](x, u_fixed)
        if nets.anchored:  # _next_costate with the anchored critic's offset given
            critic = nets.shifted_critic(x_next, k + 1, Wl[:, nu], offsets[:, nu], s)
            lam_next = ca.if_else(last, terminal_gradient(problem)(x_next), critic)
        else:
            lam_next = _next_costate(problem, nets, x_next, k + 1, Wl[:, nu], last, s)
        g = _control_gradient_function(problem, nu)(x, u_fixed, lam_next)
        obj += weight * ca.dot(g, nets.actor(x, k, Wc[:, nu], s))
    grad = ca.reshape(ca.gradient(obj, ca.vec(Wc)), nc, E)
    sample = ca.Function("actor_sample", [Wc, Wct, Wl, x, k, last, offsets], [grad]).expand()
    summed = mapped(sample, N_samples, [0, 1, 2], [0], jit)
    Wc_in = ca.MX.sym("W_c", nc, E)
    Wl_in = ca.MX.sym("W_lambda", nl, E)
    X = ca.MX.sym("X", n, N_samples)
    K = ca.MX.sym("K", 1, N_samples)
    L = ca.MX.sym("last", 1, N_samples)
    O = ca.MX.sym("offsets", n, E * N_samples)
    g = summed(Wc_in, Wc_in, Wl_in, X, K, L, O)
    return ca.Function("actor_gradient", [Wc_in, Wl_in, X, K, L, O], [g / N_samples],
                       ["W_c", "W_lambda", "X", "K", "last", "offsets"], ["gradient"])


def hamiltonian_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray) -> ca.Function:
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
    s = ca.DM(scales)
    U = [nets.actor(x, k, Wc[:, nu], s) for nu in range(E)]
    X_next = [problem.dynamics[nu](x, U[nu]) for nu in range(E)]
    x_bar = sum(X_next) / E
    H = []
    for nu in range(E):
        step = X_next[nu] - x_bar
        dV = sum(w * ca.dot(_next_costate(problem, nets, x_bar + node * step, k + 1, Wl[:, nu], last, s), step)
                 for node, w in zip(_GL_NODES, _GL_WEIGHTS))
        H.append(problem.stage[nu](x, U[nu]) + dV)
    return ca.Function("hamiltonian", [x, k, Wc, Wl, last], [ca.vertcat(*H), ca.horzcat(*U), ca.horzcat(*X_next)],
                       ["x", "k", "W_c", "W_lambda", "last"], ["H", "U", "X_next"]).expand()


def policy_step_function(problem: ModeFunctions, nets: NetworkFunctions, scales: np.ndarray) -> ca.Function:
    """``(x, xi_onehot, k, W_c, w_a) -> logits (E,), U (m, E), X_next (n, E)`` for simulation."""
    n, E = problem.n_states, problem.n_modes
    x = ca.SX.sym("x", n)
    xi = ca.SX.sym("xi", E)
    k = ca.SX.sym("k")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    wa = ca.SX.sym("w_a", nets.mode_net.n_weights)
    s = ca.DM(scales)
    U = [nets.actor(x, k, Wc[:, nu], s) for nu in range(E)]
    X_next = [problem.dynamics[nu](x, U[nu]) for nu in range(E)]
    return ca.Function("policy_step", [x, xi, k, Wc, wa],
                       [nets.mode(x, xi, k, wa, s), ca.horzcat(*U), ca.horzcat(*X_next)]).expand()


def regression_function(net_function: ca.Function, n_weights: int, n_in: list, n_out: int, scales: np.ndarray,
                        output_scale, S: int, jit: bool = False) -> ca.Function:
    """``(w, inputs..., Y) -> (loss, grad)``: ``1/(2S) sum |(net(inputs; w, s) - y) / output_scale|^2`` with the
    scales ``s`` (:meth:`Scales.vector`) and ``output_scale`` as constants."""
    w = ca.SX.sym("w", n_weights)
    ins = [ca.SX.sym(f"in{i}", d) for i, d in enumerate(n_in)]
    y = ca.SX.sym("y", n_out)
    r = (net_function(*ins, w, ca.DM(scales)) - y) / ca.DM(output_scale)
    loss = 0.5 * ca.sumsqr(r)
    sample = ca.Function("fit_sample", [w, *ins, y], [loss, ca.gradient(loss, w)]).expand()
    summed = mapped(sample, S, [0], [0, 1], jit)
    w_in = ca.MX.sym("w", n_weights)
    args = [ca.MX.sym(f"in{i}", d, S) for i, d in enumerate([*n_in, n_out])]
    loss_sum, grad_sum = summed(w_in, *args)
    return ca.Function("fit", [w_in, *args], [loss_sum / S, grad_sum / S])


def classifier_function(nets: NetworkFunctions, problem: ModeFunctions, scales: np.ndarray, S: int,
                        jit: bool = False) -> ca.Function:
    """``(w_a, X, XI, K, labels) -> (loss, grad)``: mean cross-entropy of ``NN_a`` (supervised, B.2 line 10)."""
    n, E = problem.n_states, problem.n_modes
    w = ca.SX.sym("w", nets.mode_net.n_weights)
    x, xi, k, label = ca.SX.sym("x", n), ca.SX.sym("xi", E), ca.SX.sym("k"), ca.SX.sym("label", E)
    logits = nets.mode(x, xi, k, w, ca.DM(scales))
    top = ca.mmax(logits)
    loss = top + ca.log(ca.sum1(ca.exp(logits - top))) - ca.dot(label, logits)
    sample = ca.Function("ce_sample", [w, x, xi, k, label], [loss, ca.gradient(loss, w)]).expand()
    summed = mapped(sample, S, [0], [0, 1], jit)
    w_in = ca.MX.sym("w", nets.mode_net.n_weights)
    args = [ca.MX.sym(nm, d, S) for nm, d in (("X", n), ("XI", E), ("K", 1), ("labels", E))]
    loss_sum, grad_sum = summed(w_in, *args)
    return ca.Function("classifier_fit", [w_in, *args], [loss_sum / S, grad_sum / S])
