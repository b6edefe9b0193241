"""Hybrid adaptive dynamic programming for switched systems (Section 6.2, Appendix B).

Networks (as CasADi functions of state, time index and weights, see
:mod:`sensorplan.solvers.switched.adp.functions`): a critic ``NN_lambda^xi`` per mode
approximating the costate ``lambda = dV/dx`` (6.6), an actor ``NN_c^nu`` per
mode for the continuous control, and a discrete actor ``NN_a`` for the mode.

One cycle ``l`` (Fig. 6.1):

1. simulate the current policy ``pi^l`` from ``x0`` (the only source of states);
2. critic adaptation (B.1): ``T`` iterations descending the squared distance
   between ``lambda^xi(x(k), k)`` and the dual-heuristic target of (6.7)
   ``L_x + c_x' L_u + (f_x + f_u c_x)' lambda(k+1)``, with ``lambda(k+1)`` from the
   critic of the next mode ``xi(k+1) = nu(k)`` and the boundary condition (6.8)
   ``lambda(N) = dphi/dx`` (the printed (6.14) is garbled; see docs/deviations.md, (6.14)); by default the
   target is the exact solution of that recurrence along the trajectory (6.23) and
   the squared distance is relative (``critic_target``, ``critic_weighting``);
3. actor adaptation (B.2): ``M`` iterations of (6.13) for every mode at every
   visited state;
4. discrete actor: a greedy forward pass choosing ``nu(k)`` by the Hamiltonian
   criterion (6.11)-(6.12) gives labels on which ``NN_a`` is trained by
   supervised learning (cross-entropy, Adam);
5. record the cost (6.1)/(6.17) of the new policy re-simulated from ``x0``,
   its mode sequence and the critic residual; stop when the cost changes by
   less than ``tol`` (relative) with the same modes, or after ``max_cycles``.

What the learner uses: the states it simulates, the values of ``L_nu`` and the
AD derivatives ``L_x, L_u, f_x, f_u, dphi/dx`` at those states and at the
one-step candidates ``f_nu(x(k), c_nu(x(k), k))``; never the matrices of an LQ
problem, a Riccati solution or the optimum (the LQ-specific initialisations
(6.21) and ``"lqr"`` use the matrices, as the dissertation's (6.21) does). With
``anchor="auto"`` it also evaluates ``f_nu, L_nu, phi`` and their gradients once at
``x = 0, u = 0`` to decide whether the origin is a regulator's equilibrium.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, SwitchedProblem
from sensorplan.ocp.codegen import NumpyFunction
from sensorplan.solvers.switched.adp.functions import (
    Scales, actor_gradient_function, classifier_function, critic_gradient_function, critic_offsets_function,
    critic_target_function,
    dhp_terms_function, hamiltonian_function, network_functions, origin_is_equilibrium, policy_step_function,
    regression_function, terminal_gradient)
from sensorplan.solvers.switched.adp.problem import ModeFunctions, mode_functions
from sensorplan.solvers.switched.adp.steps import Descent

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
        Compile the critic and actor updates and the supervised and Levenberg-Marquardt fits to C
        (:func:`sensorplan.solvers.switched.adp.functions.mapped`: one library per problem and network
        shape, cached on disk and shared by every seed; the same numbers as without).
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

    def copy(self) -> "Weights":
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
        self.nets = network_functions(problem, options.critic_hidden, options.actor_hidden, options.mode_hidden,
                                      self.anchored)
        self.s = scales.vector(problem)
        self.terminal_gradient = terminal_gradient(problem)
        N, R = problem.N, options.n_rollouts
        self.n_samples = N * R
        self.k = np.arange(N, dtype=float).reshape(1, N)
        self.last = (np.arange(N) == N - 1).astype(float).reshape(1, N)
        self.k_all, self.last_all = np.tile(self.k, R), np.tile(self.last, R)
        self.rng = np.random.default_rng(seed)
        self._descents, self._bootstrap = {}, {}

    # Every function bakes the scales in as constants (as the networks of Section 6.3 are fixed affine maps):
    # CasADi folds constant factors (e.g. B u_scale), so an input scale would change the last bits. Built on
    # first use; compiled (``jit``) from a template that reads the constants from an input, so that one
    # library, cached on disk, serves every seed (see :func:`~sensorplan.solvers.switched.adp.functions.mapped`).
    @cached_property
    def policy_step(self):
        return policy_step_function(self.problem, self.nets, self.s)

    @cached_property
    def hamiltonian(self):
        return hamiltonian_function(self.problem, self.nets, self.s)

    @cached_property
    def classifier(self):
        return NumpyFunction(classifier_function(self.nets, self.problem, self.s, self.problem.N, self.options.jit))

    @cached_property
    def critic_targets(self):
        return NumpyFunction(critic_target_function(self.problem, self.nets, self.s, self.n_samples,
                                                    self.options.jit))

    @cached_property
    def dhp_terms(self):
        return dhp_terms_function(self.problem, self.nets, self.s).map(self.n_samples, "serial")

    @cached_property
    def critic_gradient(self):
        return NumpyFunction(critic_gradient_function(self.problem, self.nets, self.s, self.n_samples,
                                                      self.options.jit))

    @cached_property
    def shared_critic_gradient(self):
        """:attr:`critic_gradient` of one critic, for E equal critics trained on equal masks."""
        return NumpyFunction(critic_gradient_function(self.problem, self.nets, self.s, self.n_samples,
                                                      self.options.jit, n_critics=1))

    @cached_property
    def actor_gradient(self):
        return NumpyFunction(actor_gradient_function(self.problem, self.nets, self.s, self.n_samples,
                                                     self.options.jit))

    @cached_property
    def critic_offsets(self):
        return NumpyFunction(critic_offsets_function(self.problem, self.nets, self.n_samples))

    def fit(self, loss_and_grad: NumpyFunction, w0: np.ndarray, iterations: int, *data) -> np.ndarray:
        """Minimise ``w -> loss_and_grad(w, *data) = (loss, grad)`` by ``iterations`` Adam steps (Kingma and Ba
        2015, deterministic) from ``w0``.

        Used only for the supervised fits (initial networks, ``NN_a``). Adam is written by hand
        (see :class:`Adam`) because scipy's L-BFGS calls threaded BLAS on vectors of
        ~1000 weights, which was 30x slower than the fit itself on a shared machine.
        """
        w, optimiser = np.array(w0, dtype=float), Adam(ADAM_FIT_RATE)
        for _ in range(iterations):
            w = optimiser.step(w, np.asarray(loss_and_grad(w, *data)[1]).reshape(w.shape))
        return w

    def initial_fit(self, network: str, n_samples: int):
        """The regression of :func:`initialise` for the ``"actor"`` or ``"critic"`` networks over ``n_samples``."""
        p, nets = self.problem, self.nets
        net, mlp, scale = ((nets.actor, nets.actor_net, self.scales.u_scale) if network == "actor"
                           else (nets.critic, nets.critic_net, self.scales.lambda_scale))
        return NumpyFunction(regression_function(net, mlp.n_weights, [p.n_states, 1], mlp.n_out, self.s, scale,
                                                 n_samples, self.options.jit))

    def training_rollouts(self, w: "Weights", roll: "Rollout") -> list:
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
        """``T`` critic iterations (B.1) on the states of ``rolls``; returns the final RMS scaled residual.

        Equal critics (every critic starts from the same fit of (6.8)) trained on equal masks
        (``share_costate``) get equal targets and gradients at every iteration, so they stay equal:
        one is trained and copied, the same numbers as training all.
        """
        N, E = self.problem.N, self.problem.n_modes
        X, X_next, next_mode, b, A, mask = self.critic_inputs(w, rolls)
        bootstrap = self.options.critic_target == "bootstrap"
        if not bootstrap:
            targets = np.hstack([self.backward_costates(b[:, i * N:(i + 1) * N], A[:, i * N:(i + 1) * N], r.x[-1])
                                 for i, r in enumerate(rolls)])
            weighted = mask * self.sample_weights(targets)
        shared = bool(np.all(w.critic == w.critic[:, :1]) and np.all(mask == mask[:1]))
        gradient = self.shared_critic_gradient if shared else self.critic_gradient
        critic = w.critic[:, :1] if shared else w.critic
        residual = float("nan")
        if self.options.T == 0:
            return residual
        if not bootstrap:  # fixed targets: the T iterations in one call
            critic, _, res = self.descent(gradient.function, self.options.T, self.options.eta)(
                critic, X, self.k_all, targets, weighted[:1] if shared else weighted)
            residual = res.item()
        elif self.options.critic_weighting == "absolute":  # weights 1: the targets' update in the same call
            loop = self.descent(self._bootstrap_gradient(shared), self.options.T, self.options.eta)
            critic, _, res = loop(critic, X_next, self.k_all + 1, next_mode, self.last_all, b, A, X, self.k_all,
                               mask[:1] if shared else mask)
            residual = res.item()
        else:
            optimiser = make_optimiser(self.options.optimiser, self.options.eta)
            for _ in range(self.options.T):
                W = np.repeat(critic, E, axis=1) if shared else critic
                targets = self.critic_targets(W, X_next, self.k_all + 1, next_mode, self.last_all, b, A)
                weighted = mask * self.sample_weights(targets)
                g, res = gradient(critic, X, self.k_all, targets, weighted[:1] if shared else weighted)
                critic, residual = optimiser.step(critic, g), res.item()
        w.critic = np.repeat(critic, E, axis=1) if shared else critic
        return residual

    def descent(self, gradient, steps: int, rate: float) -> Descent:
        """:class:`~sensorplan.solvers.switched.adp.steps.Descent` of ``steps`` critic iterations, built once per
        learner (~0.2 s: worth it for the T = 400 iterations of every cycle's critic phase, not for the
        shorter actor phase and the supervised fits, which stay Python loops)."""
        key = (id(gradient), steps, rate)
        if key not in self._descents:
            self._descents[key] = (gradient, Descent(gradient, steps, self.options.optimiser, rate))
        return self._descents[key][1]

    def _bootstrap_gradient(self, shared: bool):
        """``(W, X_next, K_next, next_mode, last, b, A, X, K, mask) -> (gradient, residual)``: the bootstrapped
        target of the current critics and the critic gradient on it, weights 1 (``"absolute"``)."""
        if shared not in self._bootstrap:
            gradient = (self.shared_critic_gradient if shared else self.critic_gradient).function
            targets = self.critic_targets.function
            args = [ca.MX.sym(f"a{i}", targets.sparsity_in(i)) for i in range(targets.n_in())]
            W = ca.MX.sym("W", gradient.sparsity_in(0))
            X, K, mask = (ca.MX.sym(f"g{i}", gradient.sparsity_in(i)) for i in (1, 2, 4))
            target = targets.call([ca.repmat(W, 1, self.problem.n_modes) if shared else W, *args[1:]])[0]
            self._bootstrap[shared] = ca.Function("bootstrap_gradient", [W, *args[1:], X, K, mask],
                                                  gradient.call([W, X, K, target, mask]))
        return self._bootstrap[shared]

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
        offsets = self.critic_offsets(w.critic, self.k_all)
        for _ in range(self.options.M):
            g = self.actor_gradient(w.actor, w.critic, X, self.k_all, self.last_all, offsets)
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
        w.mode = self.fit(self.classifier, w.mode, self.options.classifier_iterations, X, XI, K, labels)
        predicted = np.array([np.argmax(np.asarray(self.nets.mode(X[:, k], XI[:, k], k, w.mode, self.s)).ravel())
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


ADAM_FIT_RATE = 1e-2  # Adam's step size in the supervised fits (initial networks, NN_a)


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
        fit = learner.initial_fit("actor", S)
        for nu in range(E):
            target = -(gains[nu] @ XS)
            w.actor[:, nu] = learner.fit(fit, w.actor[:, nu], options.init_iterations, XS, KS, target)
    x = ca.SX.sym("x", n)
    phi_x = ca.Function("phi_x", [x], [ca.gradient(functions.terminal(x), x)]).map(S)
    lam_target = np.asarray(phi_x(XS))
    fit = learner.initial_fit("critic", S)
    critic0 = learner.fit(fit, w.critic[:, 0], options.init_iterations, XS, KS, lam_target)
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
        from sensorplan.solvers.switched.adp.descent import DescentCycle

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
