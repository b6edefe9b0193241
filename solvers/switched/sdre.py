"""The dissertation's switched Riccati recursion "SDRE" (6.19)-(6.20), a heuristic.

(6.19) is the Riccati step of one mode, and (6.20) picks the mode at step k by
minimising the Hamiltonian. With the quadratic cost-to-go ``x' P(k+1) x`` of
the current sweep, the Hamiltonian minimised over ``u`` is

    H_nu(k) = min_u [x(k)'Q_nu x(k) + u'R_nu u + (A_nu x(k) + B_nu u)' P(k+1) (A_nu x(k) + B_nu u)]
            = x(k)' rho_nu(P(k+1)) x(k),

so (6.20) reads ``nu(k) = argmin_nu x(k)' rho_nu(P(k+1)) x(k)``. This needs
``x(k)``, which the backward sweep does not have; the print leaves this open.
Here it is solved by forward-backward sweeps: the backward sweep (6.19)-(6.20)
uses the states of the previous forward pass; the forward pass simulates the
resulting time-varying LQR from ``x0``. The sweeps stop at a fixed point (the
mode sequence repeats) or when the sequence cycles, returning the best
iterate. Unlike the exact switched LQR (:mod:`sensorplan.solvers.switched.exact`),
one matrix per step cannot represent the min-of-quadratics value function, so
the result is only a local (fixed-point) solution; see docs/deviations.md.
"""
from __future__ import annotations

import time

import numpy as np

from sensorplan.models.switched import SwitchedLQ, SwitchedTrajectory, trajectory
from sensorplan.solvers.switched.exact import fixed_sequence_lq, riccati_step


def _backward_sweep(problem: SwitchedLQ, x_guess: np.ndarray) -> np.ndarray:
    """Modes (N,) from (6.19)-(6.20) with the Hamiltonian evaluated on ``x_guess`` (N+1, n)."""
    P = problem.Pf
    modes = np.empty(problem.N, dtype=int)
    for k in range(problem.N - 1, -1, -1):
        candidates = [riccati_step(problem, mode, P)[0] for mode in range(1, problem.n_modes + 1)]
        hamiltonian = [x_guess[k] @ Pc @ x_guess[k] for Pc in candidates]
        best = int(np.argmin(hamiltonian))
        modes[k], P = best + 1, candidates[best]
    return modes


def _initial_states(problem: SwitchedLQ) -> np.ndarray:
    """States of the best single-mode finite-horizon LQR: the sweep's starting guess."""
    runs = [fixed_sequence_lq(problem, np.full(problem.N, mode)) for mode in range(1, problem.n_modes + 1)]
    return min(runs, key=lambda r: r.cost).x


def solve_sdre(problem: SwitchedLQ, max_sweeps: int = 50, x_guess=None) -> SwitchedTrajectory:
    """Forward-backward sweeps of (6.19)-(6.20) to a fixed point.

    Parameters
    ----------
    problem : SwitchedLQ
    max_sweeps : int
        Limit on backward/forward sweep pairs.
    x_guess : ndarray, shape (N+1, n), optional
        Initial state trajectory; default: the best single-mode LQR's.

    Returns
    -------
    SwitchedTrajectory
        ``status`` is ``"converged"`` (mode sequence reproduced itself),
        ``"cycle"`` (sequences repeat with period > 1; the best is returned) or
        ``"max_sweeps"``.
    """
    start = time.perf_counter()
    x = _initial_states(problem) if x_guess is None else np.asarray(x_guess, dtype=float)
    seen, best, status = [], None, "max_sweeps"
    for _ in range(max_sweeps):
        modes = _backward_sweep(problem, x)
        key = modes.tobytes()
        if seen and key == seen[-1]:  # a sequence seen before: its result is already in ``best``
            status = "converged"
            break
        if key in seen:
            status = "cycle"
            break
        seen.append(key)
        result = fixed_sequence_lq(problem, modes)
        if best is None or result.cost < best.cost:
            best = result
        x = result.x
    return trajectory(problem, "sdre", best.modes, best.u, status, time.perf_counter() - start)
