"""A descent version of the hybrid ADP cycle (Section 6.2, Appendix B, Lemma 3).

The cycle of Appendix B is policy iteration on one simulated trajectory: the
critic is fitted to the costates of the current policy along its trajectory
and the actors take ``M`` steps of (6.13) with the states and the critic held
fixed. On a nonlinear problem these steps overshoot (the states and the costates
move with the policy), so the cost (6.17) need not decrease from one cycle to
the next. Lemma 3 only promises a non-increasing cost for a small enough rate;
this module makes that promise operational:

1. **critic**: each ``NN_lambda^xi`` is fitted by damped Gauss-Newton
   (Levenberg-Marquardt) to the exact solution of the DHP recurrence (6.23)
   along the trajectory, ``lambda(k) = L_x + c_x' L_u + (f_x + f_u c_x)' lambda(k+1)``,
   ``lambda(N) = dphi/dx`` (6.8), i.e. the ``T >> 1`` limit of B.1 that Lemma 1
   assumes;
2. **actors**: at every visited state ``x(k)`` and for every mode ``nu`` the
   bracket of (6.13), ``G = L_u + f_u' lambda^nu(f_nu(x(k), u), k+1)``, gives a
   control target ``u - alpha G / h`` (``h``: the control curvature of
   :class:`~sensorplan.solvers.adp_functions.Scales`), clipped to the control
   bounds; the actor ``NN_c^nu`` is fitted to these targets by Levenberg-Marquardt.
   Along the modes the policy uses, ``G`` is the exact gradient of (6.17) with
   respect to the control at step ``k`` (the closed-loop costate), so for a small
   ``alpha`` the change is a descent step: (6.13) preconditioned in sample space;
3. **discrete actor**: ``NN_a`` is refitted to the Hamiltonian minimisers
   (6.11)-(6.12) of the new networks, as in Appendix B;
4. **step control**: the new policy is simulated from ``x0``; it is accepted if
   its cost (6.17) is lower than the current one (trying, in this order, ``NN_a``
   refitted to the Hamiltonian minimisers, the previous ``NN_a``, and ``NN_a`` refitted
   to the current mode sequence along the new states), otherwise ``alpha`` is halved and the step retried, up to
   ``max_backtracks`` times. ``alpha`` doubles after a step accepted at the first try.

What the learner uses is what Appendix B uses: simulated states, stage costs and
the AD derivatives of ``f_nu, L_nu, phi`` and of the networks at those states, and
the simulated cost from ``x0`` (which the cycle of Appendix B records anyway).
The LM fits are written by hand (a few lines of numpy on the CasADi Jacobians)
because scipy's ``least_squares`` does not warm-start its damping between calls.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from sensorplan.solvers import adp_functions as fns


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


def control_gradient_function(problem, nets: fns.NetworkFunctions) -> ca.Function:
    """``(x, k, W_c, W_lambda, last) -> U (m, E), G (m, E)``: each actor's control at ``x`` and the
    bracket of (6.13) ``L_u + f_u' lambda^nu(f_nu(x, u), k+1)`` (or ``dphi/dx`` at ``k+1 = N``, (6.8))."""
    n, E = problem.n_states, problem.n_modes
    x, k, last = ca.SX.sym("x", n), ca.SX.sym("k"), ca.SX.sym("last")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    Wl = ca.SX.sym("W_lambda", nets.critic_net.n_weights, E)
    U, G = [], []
    for nu in range(E):
        u = nets.actor(x, k, Wc[:, nu])
        lam = fns._next_costate(problem, nets, problem.dynamics[nu](x, u), k + 1, Wl[:, nu], last)
        U.append(u)
        G.append(fns._control_gradient_function(problem, nu)(x, u, lam))
    return ca.Function("control_gradient", [x, k, Wc, Wl, last], [ca.horzcat(*U), ca.horzcat(*G)]).expand()


class DescentCycle:
    """The cycle of the module docstring; call it as ``learner.cycle``: ``(w, roll) -> (roll, residual, accuracy)``.

    Parameters
    ----------
    learner : sensorplan.solvers.hybrid_adp.HybridADP
    step : float
        Initial ``alpha`` (dimensionless: 1 is a Newton step for the curvature ``h``).
    max_step : float
        Upper limit of ``alpha``.
    max_backtracks : int
        Halvings of ``alpha`` tried per cycle before the cycle keeps the current policy.
    saturation : float
        Control targets are clipped to ``saturation * u_max`` (the actors' ``tanh``
        output reaches ``u_max`` only asymptotically), or to the current control if larger.
    """

    def __init__(self, learner, step: float = 0.1, max_step: float = 4.0, max_backtracks: int = 8,
                 saturation: float = 0.999, momentum: float = 0.0):
        p, nets, scales = learner.problem, learner.nets, learner.scales
        self.learner, self.alpha, self.max_step = learner, float(step), float(max_step)
        self.max_backtracks, self.saturation = int(max_backtracks), float(saturation)
        self.momentum, self.last_change = float(momentum), None
        N = p.N
        self.critic_fit = fit_jacobian_function(nets.critic, nets.critic_net.n_weights, p.n_states,
                                                scales.lambda_scale, N)
        self.u_norm = np.asarray(scales.u_scale if p.u_max is None else p.u_max, dtype=float)
        self.actor_fit = fit_jacobian_function(nets.actor, nets.actor_net.n_weights, p.n_states, self.u_norm, N)
        self.gradient = control_gradient_function(p, nets).map(N, "serial")

    def adapt_critic(self, w, roll) -> float:
        """LM fit of every critic to the exact solution of (6.23) along ``roll`` (``share_costate``, (6.10))."""
        learner = self.learner
        X, _, _, b, A, mask = learner.critic_inputs(w, [roll])
        targets = learner.backward_costates(b, A, roll.x[-1]) / learner.scales.lambda_scale[:, None]
        residuals = []
        for xi in range(learner.problem.n_modes):
            w.critic[:, xi], res = levenberg_marquardt(self.critic_fit, w.critic[:, xi], X, learner.k, targets)
            residuals.append(res)
        return float(max(residuals))

    def control_targets(self, w, roll) -> tuple:
        """Current controls ``U`` and descent directions ``-G / h`` of every actor, each (m, E, N)."""
        learner = self.learner
        p = learner.problem
        U, G = (np.asarray(v) for v in self.gradient(roll.x[:-1].T, learner.k, w.actor, w.critic, learner.last))
        U = U.reshape(p.n_controls, p.n_modes, p.N, order="F")
        G = G.reshape(p.n_controls, p.n_modes, p.N, order="F")
        return U, -G / learner.scales.curvature

    def fit_actors(self, w, roll, U, D, alpha: float, extra=None) -> None:
        learner = self.learner
        p = learner.problem
        X = roll.x[:-1].T
        for nu in range(p.n_modes):
            target = U[:, nu] + alpha * D[:, nu]
            if extra is not None:
                target = target + extra * (roll.modes - 1 == nu)
            if p.u_max is not None:
                bound = np.maximum(self.saturation * p.u_max[:, None], np.abs(U[:, nu]))
                target = np.clip(target, -bound, bound)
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

    def __call__(self, w, roll) -> tuple:
        learner = self.learner
        residual = self.adapt_critic(w, roll)
        U, D = self.control_targets(w, roll)
        start = w.copy()
        for attempt in range(self.max_backtracks + 1):
            heavy_ball = self.momentum * self.last_change if attempt == 0 and self.last_change is not None else None
            self.fit_actors(w, roll, U, D, self.alpha, heavy_ball)
            for candidate, accuracy in self.mode_candidates(w, roll):
                if candidate.cost < roll.cost:
                    if attempt == 0:
                        self.alpha = min(2 * self.alpha, self.max_step)
                    same = np.array_equal(candidate.modes, roll.modes)
                    self.last_change = (candidate.u - roll.u).T if same else None
                    return candidate, residual, accuracy
            w.actor, w.mode = start.actor.copy(), start.mode.copy()
            if heavy_ball is None:
                self.alpha /= 2
        self.last_change = None
        return roll, residual, float("nan")
