"""A descent version of the hybrid ADP cycle (Section 6.2, Appendix B, Lemma 3).

The cycle of Appendix B is policy iteration on one simulated trajectory: the
critic is fitted to the costates of the current policy along its trajectory
and the actors take ``M`` steps of (6.13) with the states and the critic held
fixed. On a nonlinear problem these steps overshoot (the states and the costates
move with the policy), so the cost (6.17) need not decrease from one cycle to
the next. Lemma 3 only promises a non-increasing cost for a small enough rate;
this cycle makes that promise operational and fast:

1. **critic**: each ``NN_lambda^xi`` is fitted by damped Gauss-Newton
   (Levenberg-Marquardt) to the costates of the trajectory,
   ``lambda(k) = L_x + f_x' lambda(k+1)``, ``lambda(N) = dphi/dx`` (6.8): the recurrence
   (6.7) solved exactly along the trajectory (the ``T >> 1`` limit of B.1), without the
   actor-feedback terms ``c_x' (L_u + f_u' lambda(k+1))``, because step 3 refits the
   actors so that the new trajectory reproduces a chosen control *sequence*; the
   feedback terms vanish where (6.5) holds, so the fixed point is that of (6.7);
2. **gradient**: the bracket of (6.13), ``g(k) = L_u + f_u' lambda^nu(f_nu(x(k), u(k)), k+1)``,
   on the modes the policy uses is then the gradient of (6.17) with respect to the
   control at step ``k``; for every other mode it is the one-step rule (6.13);
3. **actors**: the control sequence moves along ``d = -B g`` (clipped to the bounds),
   with ``B`` the BFGS inverse-Hessian estimate built from the gradients of successive
   cycles (reset when the mode sequence changes; ``B = alpha / h`` initially, ``h`` the
   curvature of :class:`~sensorplan.solvers.switched.adp.functions.Scales`); each ``NN_c^nu`` is
   fitted by Levenberg-Marquardt to the new controls at the new states where ``nu``
   is used, and to the one-step targets ``u - alpha g / h`` at the other visited states;
4. **discrete actor**: ``NN_a`` is refitted to the Hamiltonian minimisers (6.11)-(6.12)
   of the new networks, as in Appendix B;
5. **step control**: the new policy is simulated from ``x0``; it is accepted if its
   cost (6.17) is lower than the current one (trying, in this order, ``NN_a`` refitted
   to the Hamiltonian minimisers, the previous ``NN_a``, and ``NN_a`` refitted to the
   current mode sequence along the new states), otherwise the step is halved, up to
   ``max_backtracks`` times, and then the gradient step ``-alpha g / h`` is tried the
   same way (and ``B`` restarted); a cycle that finds no lower cost keeps the policy;
6. **mode exploration**: a mode sequence that the Hamiltonian minimisers propose but that
   loses with the current actors (they were adapted to the old sequence) is given
   ``explore_cycles`` descent cycles of its own when the cycle lowered the cost by less
   than ``explore_below``; it replaces the policy if it ends with a lower cost (each
   proposed sequence is explored once). Without it the discrete actor stays at the
   switching instant it first found (one or two steps off, +2 % to +7 % on the sensor);
   it remains a local search: 1 of 10 study seeds still ends one step off.

The gradient steps of (6.13) need a rate below ``2 / lambda_max`` (Remark 3); on the
nonlinear switched sensor the Hessian of (6.17) in the controls has condition number
~400, so plain gradient steps take hundreds of cycles, which the secant update avoids.

What the learner uses is what Appendix B uses: simulated states (of its policy, and of
the model driven by a candidate control sequence), stage costs, the AD derivatives of
``f_nu, L_nu, phi`` and of the networks at those states, and the simulated cost from
``x0`` (which the cycle of Appendix B records anyway); never a reference solution.
The LM and BFGS steps are a few lines of numpy on CasADi Jacobians, written by hand:
scipy's ``least_squares(method="lm")`` needs at least as many residuals as weights
(here 60 residuals, 1203 critic weights), and the secant update spans cycles rather
than one ``minimize`` call.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from sensorplan.ocp.codegen import NumpyFunction
from sensorplan.solvers.switched.adp.functions import (
    NetworkFunctions, _control_gradient_function, _next_costate, mapped)


def fit_jacobian_function(net: ca.Function, n_weights: int, n_states: int, scales: np.ndarray, output_scale,
                          S: int, jit: bool = False) -> ca.Function:
    """``(w, X (n, S), K (1, S)) -> Y (p, S), J' (n_weights, S p)``: scaled outputs ``net(x, k; w, s) / output_scale``
    and their weight Jacobians (column ``s p + i`` of ``J'`` is the gradient of output ``i`` at sample ``s``);
    the scales ``s`` (:meth:`~sensorplan.solvers.switched.adp.functions.Scales.vector`) are constants."""
    w = ca.SX.sym("w", n_weights)
    x, k = ca.SX.sym("x", n_states), ca.SX.sym("k")
    y = net(x, k, w, ca.DM(scales)) / ca.DM(output_scale)
    jac_t = ca.densify(ca.jacobian(y, w).T)
    return mapped(ca.Function("fit_jacobian", [w, x, k], [y, jac_t]).expand(), S, [0], [], jit)


def levenberg_marquardt(jac_fn, w: np.ndarray, X: np.ndarray, K: np.ndarray, targets: np.ndarray,
                        iterations: int = 30, mu: float = 1e-3, tol: float = 1e-8, rtol: float = 1e-4) -> tuple:
    """Fit ``net(X, K; w)`` to ``targets`` (scaled, (p, S)) in least squares by Levenberg-Marquardt.

    ``jac_fn(w, X, K)`` returns the scaled outputs and the transposed Jacobian
    (:func:`fit_jacobian_function`, or a :class:`~sensorplan.ocp.codegen.NumpyFunction` of it).

    Steps ``dw = -J' (J J' + mu I)^{-1} r`` (the sample-space form: fewer residuals than
    weights), accepted if they lower ``|r|^2`` (then ``mu /= 3``), else ``mu *= 4``; stops when
    the RMS residual is below ``max(tol, rtol * initial RMS)``.
    Returns the weights and the final RMS residual.
    """
    def residual(weights):
        Y, J_t = (np.ascontiguousarray(v) for v in jac_fn(weights, X, K))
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


def control_gradient_function(problem, nets: NetworkFunctions, scales: np.ndarray) -> ca.Function:
    """``(x, k, W_c, W_lambda, last) -> U (m, E), G (m, E)``: each actor's control at ``x`` and the
    bracket of (6.13) ``L_u + f_u' lambda^nu(f_nu(x, u), k+1)`` (or ``dphi/dx`` at ``k+1 = N``, (6.8))."""
    n, E = problem.n_states, problem.n_modes
    x, k, last = ca.SX.sym("x", n), ca.SX.sym("k"), ca.SX.sym("last")
    Wc = ca.SX.sym("W_c", nets.actor_net.n_weights, E)
    Wl = ca.SX.sym("W_lambda", nets.critic_net.n_weights, E)
    s = ca.DM(scales)
    U, G = [], []
    for nu in range(E):
        u = nets.actor(x, k, Wc[:, nu], s)
        lam = _next_costate(problem, nets, problem.dynamics[nu](x, u), k + 1, Wl[:, nu], last, s)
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


class DescentFunctions:
    """The functions of the descent cycle of one learner, shared by its exploration branches; the fits are
    evaluated into numpy by :class:`~sensorplan.ocp.codegen.NumpyFunction`."""

    def __init__(self, learner):
        p, nets, scales = learner.problem, learner.nets, learner.scales
        u_norm = scales.u_scale if p.u_max is None else p.u_max
        self.critic_fit = NumpyFunction(fit_jacobian_function(nets.critic, nets.critic_net.n_weights, p.n_states,
                                                              learner.s, scales.lambda_scale, p.N, learner.options.jit))
        self.actor_fit = NumpyFunction(fit_jacobian_function(nets.actor, nets.actor_net.n_weights, p.n_states,
                                                             learner.s, u_norm, p.N, learner.options.jit))
        self.gradient = control_gradient_function(p, nets, learner.s).map(p.N, "serial")
        self.trajectory_terms = trajectory_terms_function(p)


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
        p, scales = learner.problem, learner.scales
        self.learner, self.alpha = learner, float(step)
        self.max_backtracks, self.saturation = int(max_backtracks), float(saturation)
        if getattr(learner, "descent_functions", None) is None:
            learner.descent_functions = DescentFunctions(learner)
        functions = learner.descent_functions
        self.critic_fit, self.actor_fit = functions.critic_fit, functions.actor_fit
        self.gradient, self.trajectory_terms = functions.gradient, functions.trajectory_terms
        self.u_norm = np.asarray(scales.u_scale if p.u_max is None else p.u_max, dtype=float)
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
            u = np.asarray(self.learner.nets.actor(x, k, w.actor[:, nu], self.learner.s)).ravel()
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
