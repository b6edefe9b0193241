"""Exact finite-horizon switched LQR, and the fixed-sequence references it is tested against.

For the switched LQ problem (6.15)-(6.17) the optimal cost-to-go is a
pointwise minimum of quadratics (Zhang, Hu and Abate, IEEE TAC 54(11), 2009):

    V_k(x) = min_{P in H_k} x' P x,   H_N = {P_f},
    H_k = { rho_i(P) : P in H_{k+1}, i = 1..M },

with the Riccati map of mode i, the step (6.19) for a fixed mode,

    rho_i(P) = Q_i + A_i' P A_i - A_i' P B_i (R_i + B_i' P B_i)^{-1} B_i' P A_i,

and gain ``K = (R_i + B_i' P B_i)^{-1} B_i' P A_i`` (``u = -K x``). Every
matrix of ``H_k`` is the exact cost of one mode sequence from step k with its
time-varying LQR, so ``min_{P in H_0} x0' P x0`` is always *achieved* (an upper
bound); pruning only removes matrices that cannot (or, relaxed, can hardly)
lower the minimum:

* dominance: ``P`` is dropped when some other ``P' <= P`` (exact, any n);
* 2-D: the exact arc-covering test (hand-written; no library does it):
  ``{x : x' P' x <= x' P x}`` is a double arc of directions for each ``P'``, and
  ``P`` is redundant iff those arcs cover the circle (see docs/deviations.md, (6.19), pruning);
* n >= 3: a certified relaxation. ``P`` is dropped when a convex combination of
  the kept matrices is ``<= (1 + eps_P) P`` (Loewner order), which implies
  ``min_{P'} x'P'x <= (1 + eps_P) x'Px`` in every direction. ``eps_P`` is the
  generalised eigenvalue ``lambda_max(P^{-1} sum_j mu_j P_j) - 1`` for pairs
  (exact for two matrices by Yuan's lemma), or from an LMI solved with cvxpy
  for larger witness sets; the certificate is recomputed from the returned
  weights so it never trusts the SDP's accuracy. Necessity is screened by
  sampling the sphere (a sampled direction where ``P`` is the strict minimum
  proves it must stay).

If step k drops matrices with slack ``eps_k = max_P eps_P`` against the kept
set, the computed value ``W_k <= (1 + eps_k) T W_{k+1}`` with the Bellman
operator ``T``, which is monotone and satisfies ``T(cV) <= c T(V)`` for
``c >= 1``; hence ``V_0 >= W_0 / prod_k (1 + eps_k)`` (the lower bound) while
``W_0`` is achieved (the upper bound). With exact pruning both are equal.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, SwitchedTrajectory, trajectory


# ----------------------------------------------------------------------------- Riccati maps

def riccati_step(problem: SwitchedLQ, mode: int, P: np.ndarray):
    """One backward step (6.19) of mode ``mode`` (1-based) on a stack of matrices.

    Parameters
    ----------
    P : ndarray, shape (K, n, n) or (n, n)

    Returns
    -------
    P_prev : ndarray, same shape as ``P``
        ``rho_mode(P)``.
    K : ndarray, shape (K, m, n) or (m, n)
        Gains, ``u = -K x``.
    """
    A, B, Q, R = (problem.A[mode - 1], problem.B[mode - 1], problem.Q[mode - 1], problem.R[mode - 1])
    P = np.asarray(P, dtype=float)
    BtP = np.swapaxes(B, -1, -2) @ P if P.ndim == 2 else np.einsum("nm,knl->kml", B, P)
    S = R + BtP @ B
    K = np.linalg.solve(S, BtP @ A)
    P_prev = Q + A.T @ P @ (A - B @ K)
    return 0.5 * (P_prev + np.swapaxes(P_prev, -1, -2)), K


def fixed_sequence_riccati(problem: SwitchedLQ, modes):
    """Time-varying Riccati recursion for a fixed mode sequence.

    Returns
    -------
    P : ndarray, shape (N+1, n, n)
        Cost-to-go matrices, ``P[N] = P_f``.
    K : ndarray, shape (N, m, n)
        Gains ``u(k) = -K[k] x(k)``.
    """
    modes = np.asarray(modes, dtype=int)
    N, n, m = len(modes), problem.n_states, problem.n_controls
    P = np.empty((N + 1, n, n))
    K = np.empty((N, m, n))
    P[N] = problem.Pf
    for k in range(N - 1, -1, -1):
        P[k], K[k] = riccati_step(problem, modes[k], P[k + 1])
    return P, K


def fixed_sequence_lq(problem: SwitchedLQ, modes) -> SwitchedTrajectory:
    """Optimal controls and cost for a fixed mode sequence (a time-varying LQ problem)."""
    start = time.perf_counter()
    modes = np.asarray(modes, dtype=int)
    if modes.shape != (problem.N,) or modes.min() < 1 or modes.max() > problem.n_modes:
        raise InputError("modes", f"expected {problem.N} modes in 1..{problem.n_modes}")
    _, K = fixed_sequence_riccati(problem, modes)
    x, u = problem.x0.copy(), np.empty((problem.N, problem.n_controls))
    for k, mode in enumerate(modes):
        u[k] = -K[k] @ x
        x = problem.A[mode - 1] @ x + problem.B[mode - 1] @ u[k]
    return trajectory(problem, "fixed-sequence", modes, u, "optimal", time.perf_counter() - start)


def single_mode_lq(problem: SwitchedLQ, mode: int) -> SwitchedTrajectory:
    """Finite-horizon Riccati baseline that stays in one mode (1-based) for all N steps."""
    result = fixed_sequence_lq(problem, np.full(problem.N, mode))
    return SwitchedTrajectory(f"mode-{mode}", result.modes, result.u, result.x, result.cost,
                              result.status, result.solve_time_s)


def infinite_horizon_gains(problem: SwitchedLQ):
    """python-control ``dlqr`` per mode: ``[(K_i, S_i, E_i), ...]`` (infinite-horizon cross-check).

    For a stabilisable mode, the finite-horizon single-mode Riccati matrices
    converge to ``S_i`` as the horizon grows.
    """
    import control

    return [control.dlqr(A, B, Q, R) for A, B, Q, R in zip(problem.A, problem.B, problem.Q, problem.R)]


def brute_force(problem: SwitchedLQ, max_sequences: int = 2_000_000):
    """Enumerate all ``M^N`` mode sequences, each a fixed-sequence LQ (reference for tests).

    The sequences are processed as one batch of time-varying Riccati
    recursions (6.19), vectorised over sequences.

    Returns
    -------
    cost : float
        ``min`` over sequences of ``x0' P_0(sequence) x0``.
    modes : ndarray of int, shape (N,)
        A minimising sequence (1-based).
    """
    M, N = problem.n_modes, problem.N
    if M ** N > max_sequences:
        raise InputError("N", f"{M}^{N} sequences exceed max_sequences={max_sequences}")
    sequences = np.array(list(itertools.product(range(1, M + 1), repeat=N)), dtype=int).reshape(-1, N)
    P = np.broadcast_to(problem.Pf, (len(sequences),) + problem.Pf.shape).copy()
    for k in range(N - 1, -1, -1):
        for mode in range(1, M + 1):
            rows = sequences[:, k] == mode
            P[rows], _ = riccati_step(problem, mode, P[rows])
    costs = np.einsum("i,kij,j->k", problem.x0, P, problem.x0)
    best = int(np.argmin(costs))
    return float(costs[best]), sequences[best]


# ----------------------------------------------------------------------------- pruning

@dataclass
class PruneStats:
    """What one pruning call did: kept indices and the certified relative slack."""

    keep: np.ndarray
    slack: float = 0.0


def _dominance(P: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Indices kept after removing matrices ``P_a >= P_b`` (b != a, exact up to round-off)."""
    K = len(P)
    alive = np.ones(K, dtype=bool)
    scale = np.max(np.abs(P), axis=(1, 2))
    for a in np.argsort(-np.trace(P, axis1=1, axis2=2)):
        others = np.flatnonzero(alive)
        others = others[others != a]
        if len(others) == 0:
            continue
        gaps = np.linalg.eigvalsh(P[a] - P[others])[:, 0]
        if np.any(gaps >= -tol * scale[a]):
            alive[a] = False
    return np.flatnonzero(alive)


def _arcs_cover_circle(D: np.ndarray) -> bool:
    """Whether ``{theta : min_j x(theta)' D_j x(theta) <= 0}`` is the whole circle, ``D`` (K, 2, 2).

    With ``x = (cos t, sin t)`` and ``theta = 2t``, ``x'Dx = alpha + r cos(theta - phi)``;
    its sublevel set ``<= 0`` is one arc of ``theta`` (or nothing, or everything).
    """
    a, b, c = D[:, 0, 0], D[:, 0, 1], D[:, 1, 1]
    alpha = 0.5 * (a + c)
    half = 0.5 * (a - c)
    r = np.hypot(half, b)
    if np.any((r <= 1e-300) & (alpha <= 0.0)):
        return True
    ok = r > 1e-300
    ratio = -alpha[ok] / r[ok]
    if np.any(ratio >= 1.0):  # alpha + r <= 0: P' <= P
        return True
    arcs = ratio > -1.0  # otherwise alpha - r > 0: P' > P in every direction
    if not np.any(arcs):
        return False
    phi = np.arctan2(b[ok][arcs], half[ok][arcs])
    width = np.arccos(ratio[arcs])
    two_pi = 2.0 * np.pi
    start = np.mod(phi + width, two_pi)
    end = start + (two_pi - 2.0 * width)
    order = np.argsort(start)
    start, end = start[order], end[order]
    # Arcs that wrap past 2 pi cover [0, end - 2 pi]; sweep the sorted starts.
    reach0 = max(0.0, float(np.max(end)) - two_pi)
    reach = np.maximum.accumulate(np.concatenate(([reach0], end)))
    return bool(np.all(start <= reach[:-1]) and reach[-1] >= two_pi)


def _prune_2d(P: np.ndarray) -> PruneStats:
    """Exact pruning in 2-D by arc covering; slack 0.

    Matrices that are the strict minimum at a sampled direction are necessary
    and kept without a test; each other matrix is first tested against those
    (a subset of the kept set: covering by a subset proves redundancy), and
    only if that fails against every matrix still kept.
    """
    alive = np.ones(len(P), dtype=bool)
    samples = int(min(max(256, 2 * len(P)), 8192))
    necessary = _sampled_necessary(_forms(P, _circle_directions(samples)), slack=0.0)
    witnesses = P[necessary]
    # Large matrices first: they are the likeliest to be covered by the others.
    for a in np.argsort(-np.trace(P, axis1=1, axis2=2)):
        if necessary[a]:
            continue
        if len(witnesses) and _arcs_cover_circle(witnesses - P[a]):
            alive[a] = False
            continue
        others = np.flatnonzero(alive)
        others = others[others != a]
        if len(others) and _arcs_cover_circle(P[others] - P[a]):
            alive[a] = False
    return PruneStats(np.flatnonzero(alive), 0.0)


def _circle_directions(count: int) -> np.ndarray:
    t = np.linspace(0.0, np.pi, count, endpoint=False)
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def _sphere_directions(n: int, count: int, seed: int = 12345) -> np.ndarray:
    x = np.random.default_rng(seed).standard_normal((count, n))
    return np.vstack([np.eye(n), x / np.linalg.norm(x, axis=1, keepdims=True)])


def _forms(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``F[a, s] = X[s]' P[a] X[s]``."""
    return np.einsum("si,aij,sj->as", X, P, X)


def _sampled_necessary(F: np.ndarray, slack: float) -> np.ndarray:
    """True where matrix ``a`` beats all others by more than ``(1 + slack)`` at a sampled direction.

    ``F[a, s] = x_s' P_a x_s``; such an ``a`` provably cannot be pruned.
    """
    if len(F) == 1:
        return np.ones(1, dtype=bool)
    order = np.argsort(F, axis=0)
    best, second = order[0], order[1]
    cols = np.arange(F.shape[1])
    strict = F[second, cols] > (1.0 + slack) * F[best, cols] + 1e-300
    necessary = np.zeros(len(F), dtype=bool)
    necessary[best[strict]] = True
    return necessary


def _pair_ratios(A_w: np.ndarray, pairs: np.ndarray, grid: int = 41) -> float:
    """``min`` over pairs and a grid of ``mu`` of ``lambda_max(mu A_i + (1 - mu) A_j)``.

    ``A_w`` are the witnesses congruence-transformed by ``P^{-1/2}``; any ``mu``
    gives a valid certificate, so the grid minimum is certified (only possibly
    conservative against the exact 1-D minimum).
    """
    mus = np.linspace(0.0, 1.0, grid)[None, :, None, None]
    S = mus * A_w[pairs[:, 0]][:, None] + (1.0 - mus) * A_w[pairs[:, 1]][:, None]
    return float(np.min(np.linalg.eigvalsh(S)[..., -1]))


def _lmi_ratio(P: np.ndarray, witnesses: np.ndarray, L_inv: np.ndarray) -> float:
    """``min t`` s.t. ``sum_j mu_j P_j <= t P``, ``mu`` in the simplex (cvxpy), certified a posteriori."""
    import cvxpy as cp

    A = [L_inv @ W @ L_inv.T for W in witnesses]
    A = [0.5 * (a + a.T) for a in A]
    n = P.shape[0]
    mu = cp.Variable(len(A), nonneg=True)
    t = cp.Variable()
    lhs = sum(mu[j] * A[j] for j in range(len(A)))
    problem = cp.Problem(cp.Minimize(t), [cp.sum(mu) == 1, t * np.eye(n) - lhs >> 0])
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        return np.inf
    if mu.value is None:
        return np.inf
    weights = np.clip(mu.value, 0.0, None)
    weights /= weights.sum()
    return float(np.linalg.eigvalsh(sum(w * a for w, a in zip(weights, A)))[-1])


def _certified_ratio(P: np.ndarray, others: np.ndarray, ratio: np.ndarray, use_lmi: bool,
                     max_witnesses: int = 6) -> float:
    """A certified upper bound on ``max_{|x|=1} min_j x'P_j x / x'Px`` (inf when none is found).

    ``ratio[j, s]`` is that quotient at sampled directions; the matrices that
    attain the sampled minimum most often are the witnesses tried in the
    pair (and LMI) certificates.
    """
    eig = np.linalg.eigvalsh(P)
    if eig[0] <= 1e-12 * max(eig[-1], 1e-300):
        return np.inf
    L_inv = np.linalg.inv(np.linalg.cholesky(P))
    counts = np.bincount(np.argmin(ratio, axis=0), minlength=len(others))
    witnesses = np.argsort(-counts)[:max_witnesses]
    witnesses = witnesses[counts[witnesses] > 0]
    A_w = L_inv @ others[witnesses] @ L_inv.T
    best = float(np.min(np.linalg.eigvalsh(A_w)[:, -1]))
    if len(witnesses) >= 2 and best > 1.0:
        pairs = np.array(list(itertools.combinations(range(len(witnesses)), 2)))
        best = min(best, _pair_ratios(A_w, pairs))
    if use_lmi and len(witnesses) > 2 and best > 1.0:
        best = min(best, _lmi_ratio(P, others[witnesses], L_inv))
    return best


def _prune_relaxed(P: np.ndarray, eps: float, use_lmi: bool) -> PruneStats:
    """Certified eps-relaxed pruning for any dimension (see the module docstring).

    Drops with a certified ratio <= 1 are exact; the others compound, so their
    ratios multiply into the step's slack, which is kept below ``1 + eps``.
    """
    n = P.shape[1]
    X = _sphere_directions(n, 64 * n * n)
    F = _forms(P, X)
    necessary = _sampled_necessary(F, slack=eps)
    alive = np.ones(len(P), dtype=bool)
    factor = 1.0
    for a in np.argsort(-np.trace(P, axis1=1, axis2=2)):
        if necessary[a]:
            continue
        others = np.flatnonzero(alive)
        others = others[others != a]
        if len(others) == 0:
            continue
        ratio = _certified_ratio(P[a], P[others], F[others] / F[a], use_lmi)
        if ratio <= 1.0:
            alive[a] = False
        elif factor * ratio <= 1.0 + eps:
            alive[a] = False
            factor *= ratio
    return PruneStats(np.flatnonzero(alive), factor - 1.0)


def prune(P: np.ndarray, eps: float = 1e-6, use_lmi: bool = False) -> PruneStats:
    """Remove matrices that do not lower ``min_a x' P[a] x``; exact in 1-D and 2-D.

    Parameters
    ----------
    P : ndarray, shape (K, n, n)
        Symmetric PSD matrices.
    eps : float
        Relative slack allowed for n >= 3 (certified; returned as ``slack``).
    use_lmi : bool
        Also try the LMI (convex-combination) certificate through cvxpy for
        matrices that pairs cannot certify (slower; sometimes prunes more).
    """
    n = P.shape[1]
    if len(P) <= 1:
        return PruneStats(np.arange(len(P)))
    if n == 1:
        return PruneStats(np.array([int(np.argmin(P[:, 0, 0]))]))
    if n == 2:
        return _prune_2d(P)
    return _prune_relaxed(P, eps, use_lmi)


# ----------------------------------------------------------------------------- the solver

@dataclass(frozen=True)
class ExactSwitchedLQR(SwitchedTrajectory):
    """Result of :func:`solve_exact`: the trajectory plus the set statistics.

    Attributes
    ----------
    set_sizes : ndarray of int, shape (N+1,)
        ``|H_k|`` after pruning, ``k = 0..N``.
    max_set_size : int
    slack : ndarray, shape (N,)
        Certified relative slack of each pruning step (0 when exact).
    """

    set_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    max_set_size: int = 0
    slack: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["max_set_size"] = int(self.max_set_size)
        out["set_sizes"] = [int(s) for s in self.set_sizes]
        return out


@dataclass
class _Layer:
    """``H_k`` with, per matrix, its mode (1-based), gain and parent index in ``H_{k+1}``."""

    P: np.ndarray
    mode: np.ndarray
    K: np.ndarray
    parent: np.ndarray


def switched_riccati_sets(problem: SwitchedLQ, eps: float = 1e-6, use_lmi: bool = False):
    """Backward pass: the pruned sets ``H_k`` and the per-step slack.

    Returns
    -------
    layers : list of _Layer, length N+1 (``layers[k]`` is ``H_k``)
    slack : ndarray, shape (N,)
    """
    n, m = problem.n_states, problem.n_controls
    layers = [None] * (problem.N + 1)
    layers[problem.N] = _Layer(problem.Pf[None], np.zeros(1, dtype=int), np.zeros((1, m, n)),
                               np.zeros(1, dtype=int))
    slack = np.zeros(problem.N)
    for k in range(problem.N - 1, -1, -1):
        nxt = layers[k + 1]
        images = [riccati_step(problem, mode, nxt.P) for mode in range(1, problem.n_modes + 1)]
        P = np.concatenate([img[0] for img in images])
        K = np.concatenate([img[1] for img in images])
        count = len(nxt.P)
        mode = np.repeat(np.arange(1, problem.n_modes + 1), count)
        parent = np.tile(np.arange(count), problem.n_modes)
        stats = prune(P, eps=eps, use_lmi=use_lmi)
        layers[k] = _Layer(P[stats.keep], mode[stats.keep], K[stats.keep], parent[stats.keep])
        slack[k] = stats.slack
    return layers, slack


def solve_exact(problem: SwitchedLQ, eps: float = 1e-6, use_lmi: bool = False) -> ExactSwitchedLQR:
    """Exact (2-D) or certified (n >= 3) optimum of the switched LQ problem (6.15)-(6.17).

    Parameters
    ----------
    problem : SwitchedLQ
    eps : float
        Relative pruning slack for n >= 3 (ignored in 1-D and 2-D, where pruning is exact).
    use_lmi : bool
        Use the cvxpy LMI certificate in addition to pairs (n >= 3).

    Returns
    -------
    ExactSwitchedLQR
        ``cost`` re-evaluated by simulation; ``upper_bound = min_{P in H_0} x0'Px0``
        (achieved by the returned modes and controls); ``lower_bound =
        upper_bound / prod_k (1 + slack_k)``.
    """
    start = time.perf_counter()
    layers, slack = switched_riccati_sets(problem, eps=eps, use_lmi=use_lmi)
    x = problem.x0.copy()
    values = np.einsum("i,aij,j->a", x, layers[0].P, x)
    index = int(np.argmin(values))
    upper = float(values[index])
    modes = np.empty(problem.N, dtype=int)
    u = np.empty((problem.N, problem.n_controls))
    for k in range(problem.N):
        layer = layers[k]
        modes[k] = layer.mode[index]
        u[k] = -layer.K[index] @ x
        x = problem.A[modes[k] - 1] @ x + problem.B[modes[k] - 1] @ u[k]
        index = int(layer.parent[index])
    lower = upper / float(np.prod(1.0 + slack))
    elapsed = time.perf_counter() - start
    base = trajectory(problem, "exact", modes, u, "optimal" if lower == upper else "certified",
                      elapsed, lower_bound=lower, upper_bound=upper)
    sizes = np.array([len(layer.P) for layer in layers], dtype=int)
    return ExactSwitchedLQR(**base.__dict__, set_sizes=sizes, max_set_size=int(sizes.max()), slack=slack)


def value_function(layers, k: int, x) -> float:
    """``V_k(x) = min_{P in H_k} x'Px`` from :func:`switched_riccati_sets`."""
    x = np.asarray(x, dtype=float)
    return float(np.min(np.einsum("i,aij,j->a", x, layers[k].P, x)))
