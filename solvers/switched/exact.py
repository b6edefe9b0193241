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

see :mod:`sensorplan.solvers.switched.pruning` (exact arc cover in 2-D, a
certified branch and bound over the sphere for n >= 3, dominance and the LMI
test as options).

If step k drops matrices with relative slack ``s_k`` against the kept set, the
computed value ``W_k <= (1 + s_k) T W_{k+1}`` with the Bellman operator ``T``,
which is monotone and satisfies ``T(cV) <= c T(V)`` for ``c >= 1``; hence
``V_0 >= W_0 / prod_k (1 + s_k)`` (the lower bound) while ``W_0`` is achieved
(the upper bound); the proof is in docs/switched.md. With exact pruning both
are equal.
"""
from __future__ import annotations

import itertools
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, SwitchedTrajectory, trajectory
from sensorplan.solvers.switched.pruning import PRUNING, PruneStats, prune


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
    undecided : int
        Matrices kept because the pruning search ran out of budget.
    """

    set_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    max_set_size: int = 0
    slack: np.ndarray = field(default_factory=lambda: np.zeros(0))
    undecided: int = 0

    @property
    def certificate(self) -> float:
        """``(upper_bound - lower_bound) / upper_bound``: what the bounds prove about ``cost``."""
        return (self.upper_bound - self.lower_bound) / self.upper_bound if self.upper_bound else 0.0

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["max_set_size"] = int(self.max_set_size)
        out["set_sizes"] = [int(s) for s in self.set_sizes]
        out["relative_certificate"] = float(self.certificate)
        out["undecided"] = int(self.undecided)
        return out


@dataclass
class _Layer:
    """``H_k`` with, per matrix, its mode (1-based), gain, parent index in ``H_{k+1}``, and a
    direction where it is the minimum (``nan``: unknown)."""

    P: np.ndarray
    mode: np.ndarray
    K: np.ndarray
    parent: np.ndarray
    undecided: int = 0
    points: np.ndarray | None = None


def stderr_progress(every_s: float = 2.0):
    """A progress callback for :func:`solve_exact`: a line on stderr every ``every_s`` seconds (none if faster)."""
    last = {"time": time.perf_counter(), "printed": False}

    def report(k: int, N: int, size: int, elapsed: float) -> None:
        if time.perf_counter() - last["time"] >= every_s or (k == 0 and last["printed"]):
            last.update(time=time.perf_counter(), printed=True)
            print(f"exact: step {N - k}/{N}, |H_{k}| = {size}, {elapsed:.1f} s", file=sys.stderr, flush=True)
    return report


def _prune_capped(P: np.ndarray, slack: float, pruning: str, max_set_size: int | None, hints) -> PruneStats:
    """:func:`prune`; over ``max_set_size`` the step is re-pruned with 10x the slack (up to 0.1)."""
    stats = prune(P, slack=slack, method=pruning, hints=hints)
    while max_set_size is not None and len(stats.keep) > max_set_size and slack < 0.1:
        slack = min(10.0 * slack, 0.1)
        stats = prune(P, slack=slack, method="sphere" if pruning == "exact" else pruning, hints=hints)
    return stats


def _preimages(problem: SwitchedLQ, mode: np.ndarray, K: np.ndarray, parent: np.ndarray, nxt) -> np.ndarray | None:
    """Directions ``x`` with ``(A_i - B_i K) x`` at the parent's winning direction.

    If the image of ``P`` under mode ``i`` is the minimum at ``x``, the closed
    loop takes ``x`` to where ``P`` is the minimum in ``H_{k+1}``: the preimages
    of those directions are where the images are likely to win (hints for the
    pruning; they prove nothing by themselves). ``nan`` rows where unknown.
    """
    if nxt.points is None:
        return None
    A = np.asarray(problem.A)[mode - 1]
    B = np.asarray(problem.B)[mode - 1]
    target = nxt.points[parent]
    known = np.all(np.isfinite(target), axis=1)
    x = np.full(target.shape, np.nan)
    try:
        x[known] = np.linalg.solve(A[known] - B[known] @ K[known], target[known][:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        return None
    return x


def switched_riccati_sets(problem: SwitchedLQ, slack: float = 1e-10, pruning: str = "exact",
                          max_set_size: int | None = None, progress=None):
    """Backward pass: the pruned sets ``H_k`` and the per-step slack.

    Parameters are those of :func:`solve_exact`.

    Returns
    -------
    layers : list of _Layer, length N+1 (``layers[k]`` is ``H_k``)
    slack : ndarray, shape (N,)
        Certified relative slack of each step.
    undecided : int
        Matrices kept only because a search budget ran out (they cost time, not accuracy).
    """
    if pruning not in PRUNING:
        raise InputError("pruning", f"expected one of {', '.join(PRUNING)}, got {pruning!r}")
    if not (np.isfinite(slack) and slack > 0.0):
        raise InputError("slack", f"expected a positive relative slack, got {slack!r}")
    n, m = problem.n_states, problem.n_controls
    start = time.perf_counter()
    layers = [None] * (problem.N + 1)
    layers[problem.N] = _Layer(problem.Pf[None], np.zeros(1, dtype=int), np.zeros((1, m, n)),
                               np.zeros(1, dtype=int))
    slacks = np.zeros(problem.N)
    undecided = 0
    with threadpool_limits(limits=1, user_api="blas"):  # small products: BLAS threads only synchronise
        for k in range(problem.N - 1, -1, -1):
            layers[k], slacks[k] = _backward_step(problem, layers[k + 1], slack, pruning, max_set_size)
            undecided += layers[k].undecided
            if progress is not None:
                progress(k, problem.N, len(layers[k].P), time.perf_counter() - start)
    return layers, slacks, undecided


def _backward_step(problem: SwitchedLQ, nxt: _Layer, slack: float, pruning: str, max_set_size):
    """``H_k`` (a _Layer) and the step's slack from ``H_{k+1}``: all mode images, pruned."""
    images = [riccati_step(problem, mode, nxt.P) for mode in range(1, problem.n_modes + 1)]
    P = np.concatenate([img[0] for img in images])
    K = np.concatenate([img[1] for img in images])
    count = len(nxt.P)
    mode = np.repeat(np.arange(1, problem.n_modes + 1), count)
    parent = np.tile(np.arange(count), problem.n_modes)
    stats = _prune_capped(P, slack, pruning, max_set_size, _preimages(problem, mode, K, parent, nxt))
    keep = stats.keep
    return _Layer(P[keep], mode[keep], K[keep], parent[keep], stats.undecided, stats.points), stats.slack


def solve_exact(problem: SwitchedLQ, slack: float = 1e-10, pruning: str = "exact",
                max_set_size: int | None = None, progress=None) -> ExactSwitchedLQR:
    """Exact (2-D) or certified (n >= 3) optimum of the switched LQ problem (6.15)-(6.17).

    Parameters
    ----------
    problem : SwitchedLQ
    slack : float
        Relative slack ``s`` of one pruning step for n >= 3 (a round-off guard by
        default; larger values give the relaxed mode). 2-D pruning is exact.
    pruning : {"exact", "sphere", "dominance", "lmi"}
        Pruning test (:func:`sensorplan.solvers.switched.pruning.prune`).
    max_set_size : int, optional
        Set-size cap: a step whose pruned set is larger is re-pruned with 10x
        the slack (up to 0.1); the certificate accounts for it.
    progress : callable, optional
        ``progress(k, N, |H_k|, elapsed_s)`` after each step (see :func:`stderr_progress`).

    Returns
    -------
    ExactSwitchedLQR
        ``cost`` re-evaluated by simulation; ``upper_bound = min_{P in H_0} x0'Px0``
        (achieved by the returned modes and controls); ``lower_bound =
        upper_bound / prod_k (1 + slack_k)``.
    """
    start = time.perf_counter()
    layers, slacks, undecided = switched_riccati_sets(problem, slack, pruning, max_set_size, progress)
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
    lower = upper / float(np.prod(1.0 + slacks))
    elapsed = time.perf_counter() - start
    base = trajectory(problem, "exact", modes, u, "optimal" if lower == upper else "certified",
                      elapsed, lower_bound=lower, upper_bound=upper)
    sizes = np.array([len(layer.P) for layer in layers], dtype=int)
    return ExactSwitchedLQR(**base.__dict__, set_sizes=sizes, max_set_size=int(sizes.max()), slack=slacks,
                            undecided=undecided)


def value_function(layers, k: int, x) -> float:
    """``V_k(x) = min_{P in H_k} x'Px`` from :func:`switched_riccati_sets`."""
    x = np.asarray(x, dtype=float)
    return float(np.min(np.einsum("i,aij,j->a", x, layers[k].P, x)))
