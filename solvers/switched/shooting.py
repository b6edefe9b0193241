"""Multiple-shooting transcriptions of the switched LQ problem (6.15)-(6.17).

Built on :class:`sensorplan.ocp.problem.OCP` with discrete dynamics; the states
``x_0..x_N`` are decision variables tied by the gap constraints (direct
multiple shooting). Three problems:

* :func:`fixed_sequence_qp` -- the mode sequence fixed (a per-interval one-hot
  parameter ``w``): a convex equality-constrained QP in ``(x, u)``, solved by
  CasADi's ``sqpmethod`` with ``qrqp`` (one Newton step is exact for a QP).
  It must equal the time-varying Riccati cost of that sequence.
* :func:`solve_minlp` -- free modes as a convex MIQP for bonmin (B-BB):
  binary indicators ``w_k in {0,1}^M`` with ``sum_i w_{k,i} = 1``, and the
  *disaggregated* (convex-hull-style) reformulation: per-mode copies
  ``xi_{k,i}`` of the state and ``u_{k,i}`` of the control with

      x_k = sum_i xi_{k,i},     x_{k+1} = sum_i (A_i xi_{k,i} + B_i u_{k,i}),
      |xi_{k,i}| <= M_x w_{k,i},  |u_{k,i}| <= M_u w_{k,i}   (big-M, elementwise),
      cost  x_N' P_f x_N + sum_k sum_i (xi_{k,i}' Q_i xi_{k,i} + u_{k,i}' R_i u_{k,i}).

  For one-hot ``w`` the copies of the inactive modes vanish and this is
  exactly (6.15)-(6.17); the mode-times-state products ``w_i A_i x`` of the
  direct formulation (bilinear, nonconvex) never appear, so the objective is
  a convex quadratic and all constraints are linear: bonmin's B-BB is then a
  global method. ``M_x``, ``M_u`` are *valid* bounds derived from an upper
  bound ``J_ub`` of the optimum (any feasible cost, here the best single-mode
  LQR): ``u'R u <= J_ub`` gives ``|u| <= sqrt(J_ub / lambda_min(R))``, and
  ``x'Q x <= J_ub`` (when all ``Q_i > 0``) or forward propagation through
  ``max ||A_i||``, ``max ||B_i||`` gives ``M_x``; an optimal trajectory
  satisfies them, so nothing is cut off.
* :func:`solve_relaxed` -- the same problem with ``w`` in the simplex
  (continuous): a convex QP whose optimum is a lower bound of the switched
  optimum (IPOPT).
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, SwitchedTrajectory, trajectory
from sensorplan.ocp.problem import OCP
from sensorplan.solvers.switched.exact import fixed_sequence_riccati


def _quad(v, M) -> ca.SX:
    return v.T @ ca.DM(M) @ v


def fixed_sequence_ocp(problem: SwitchedLQ) -> OCP:
    """The QP of a fixed mode sequence; the sequence is the per-interval parameter ``w`` (N, M)."""
    ocp = OCP(N=problem.N, T=float(problem.N))
    x = ocp.state("x", problem.n_states)
    u = ocp.control("u", problem.n_controls)
    w = ocp.parameter("w", problem.n_modes, grid="control")
    x0 = ocp.parameter("x0", problem.n_states)
    modes = range(problem.n_modes)
    ocp.set_discrete(sum(w[i] * (ca.DM(problem.A[i]) @ x + ca.DM(problem.B[i]) @ u) for i in modes))
    ocp.add_stage_cost(sum(w[i] * (_quad(x, problem.Q[i]) + _quad(u, problem.R[i])) for i in modes))
    ocp.add_terminal_cost(_quad(x, problem.Pf))
    ocp.subject_to_initial(x == x0)
    return ocp


def _one_hot(problem: SwitchedLQ, modes) -> np.ndarray:
    modes = np.asarray(modes, dtype=int)
    if modes.shape != (problem.N,) or modes.min() < 1 or modes.max() > problem.n_modes:
        raise InputError("modes", f"expected {problem.N} modes in 1..{problem.n_modes}")
    return np.eye(problem.n_modes)[modes - 1]


def fixed_sequence_qp(problem: SwitchedLQ, modes) -> SwitchedTrajectory:
    """Solve the fixed-sequence multiple-shooting QP (``modes`` 1-based, shape (N,)).

    ``lower_bound`` and ``upper_bound`` are left empty; the QP objective is in
    ``cost`` only after re-simulation (identical for a converged QP).
    """
    start = time.perf_counter()
    ocp = fixed_sequence_ocp(problem)
    sol = ocp.solve(params={"w": _one_hot(problem, modes), "x0": problem.x0}, solver="sqpmethod",
                    options={"max_iter": 10})
    return trajectory(problem, "shooting", modes, sol.u, sol.status, time.perf_counter() - start)


def big_m_bounds(problem: SwitchedLQ, upper_bound: float) -> tuple[float, float]:
    """Valid elementwise bounds ``(M_x, M_u)`` on any trajectory of cost <= ``upper_bound``."""
    r_min = min(float(np.linalg.eigvalsh(R)[0]) for R in problem.R)
    m_u = np.sqrt(upper_bound / r_min)
    q_min = min(float(np.linalg.eigvalsh(Q)[0]) for Q in problem.Q)
    a_max = max(float(np.linalg.norm(A, 2)) for A in problem.A)
    b_max = max(float(np.linalg.norm(B, 2)) for B in problem.B)
    reach, m_x = float(np.linalg.norm(problem.x0)), float(np.linalg.norm(problem.x0))
    for _ in range(problem.N - 1):
        reach = a_max * reach + b_max * m_u
        m_x = max(m_x, reach)
    if q_min > 1e-12 * max(float(np.linalg.norm(Q, 2)) for Q in problem.Q):
        m_x = min(m_x, max(np.sqrt(upper_bound / q_min), float(np.linalg.norm(problem.x0))))
    return 1.01 * m_x, 1.01 * m_u


def disaggregated_ocp(problem: SwitchedLQ, m_x: float, m_u: float, discrete: bool) -> OCP:
    """The disaggregated switched LQ transcription (module docstring); ``w`` binary iff ``discrete``."""
    n, m, M = problem.n_states, problem.n_controls, problem.n_modes
    ocp = OCP(N=problem.N, T=float(problem.N))
    x = ocp.state("x", n)
    xi = [ocp.control(f"xi{i + 1}", n) for i in range(M)]
    ui = [ocp.control(f"u{i + 1}", m) for i in range(M)]
    w = ocp.control("w", M, discrete=discrete)
    x0 = ocp.parameter("x0", n)
    ocp.set_discrete(sum(ca.DM(problem.A[i]) @ xi[i] + ca.DM(problem.B[i]) @ ui[i] for i in range(M)))
    ocp.add_stage_cost(sum(_quad(xi[i], problem.Q[i]) + _quad(ui[i], problem.R[i]) for i in range(M)))
    ocp.add_terminal_cost(_quad(x, problem.Pf))
    ocp.subject_to_initial(x == x0)
    ocp.subject_to(sum(xi[i] for i in range(M)) - x == 0)
    ocp.subject_to(ca.sum1(w) == 1)
    for i in range(M):
        for j in range(n):
            ocp.subject_to(xi[i][j] - m_x * w[i] <= 0)
            ocp.subject_to(xi[i][j] + m_x * w[i] >= 0)
        for j in range(m):
            ocp.subject_to(ui[i][j] - m_u * w[i] <= 0)
            ocp.subject_to(ui[i][j] + m_u * w[i] >= 0)
    ocp.set_bounds(w, 0.0, 1.0)
    return ocp


def _upper_bound(problem: SwitchedLQ) -> float:
    """The best single-mode finite-horizon LQR cost: a feasible value of (6.17)."""
    x0 = problem.x0
    return min(float(x0 @ fixed_sequence_riccati(problem, np.full(problem.N, mode))[0][0] @ x0)
               for mode in range(1, problem.n_modes + 1))


def _decode(problem: SwitchedLQ, sol):
    """Modes (argmax of w, 1-based) and the control ``sum_i u_i`` from an OCP solution."""
    M, m = problem.n_modes, problem.n_controls
    n = problem.n_states
    u_all = sol.u  # columns: xi1..xiM (n each), u1..uM (m each), w (M)
    offset = M * n
    u = sum(u_all[:, offset + i * m: offset + (i + 1) * m] for i in range(M))
    w = u_all[:, offset + M * m: offset + M * m + M]
    return np.argmax(w, axis=1) + 1, u, w


def _warm_start_guess(problem: SwitchedLQ, start: SwitchedTrajectory) -> dict:
    """The MIQP variables of a feasible trajectory: one-hot ``w``, ``xi_i``/``u_i`` zero off its mode."""
    guess = {"x": start.x, "w": np.eye(problem.n_modes)[start.modes - 1]}
    for i in range(problem.n_modes):
        on = (start.modes == i + 1)[:, None]
        guess[f"xi{i + 1}"] = np.where(on, start.x[:-1], 0.0)
        guess[f"u{i + 1}"] = np.where(on, start.u, 0.0)
    return guess


def solve_minlp(problem: SwitchedLQ, time_limit_s: float = 120.0, upper_bound: float | None = None,
                warm_start: SwitchedTrajectory | None = None, node_limit: int | None = None):
    """Free modes by bonmin (B-BB) on the convex disaggregated MIQP.

    Parameters
    ----------
    time_limit_s : float
        bonmin's time limit (CPU s). Where it binds, the result depends on the machine's speed.
    node_limit : int, optional
        bonmin's limit on branch-and-bound nodes: a limit that binds at the same point on every
        machine, so a sweep's rows are reproducible (with ``time_limit_s`` only as a safety net).
    upper_bound : float, optional
        Cost used for the big-M bounds; default the warm start's cost, else the best single-mode LQR.
    warm_start : SwitchedTrajectory, optional
        A feasible trajectory (e.g. :func:`sensorplan.solvers.switched.sdre.solve_sdre`):
        bonmin's initial point, and its cost is bonmin's cutoff (nodes that
        cannot beat it are pruned) and the incumbent if bonmin finds nothing better.

    Returns
    -------
    SwitchedTrajectory
        ``status`` is bonmin's (``SUCCESS``: optimal within a relative gap of
        1e-6; ``LIMIT_EXCEEDED``: time or node limit, nothing proved beyond the
        returned incumbent). ``upper_bound`` is the returned trajectory's cost;
        ``method`` is ``"minlp"`` when bonmin's point is returned and
        ``"minlp (warm start)"`` when the incumbent is the warm start. Raises
        SolverError when bonmin fails without a warm start.
    """
    start = time.perf_counter()
    if upper_bound is None:
        upper_bound = warm_start.cost if warm_start is not None else _upper_bound(problem)
    m_x, m_u = big_m_bounds(problem, float(upper_bound))
    ocp = disaggregated_ocp(problem, m_x, m_u, discrete=True)
    options = {"bonmin.time_limit": float(time_limit_s), "bonmin.algorithm": "B-BB",
               "bonmin.allowable_gap": 0.0, "bonmin.allowable_fraction_gap": 1e-6}
    if node_limit is not None:
        options["bonmin.node_limit"] = int(node_limit)
    guess = {"w": np.eye(problem.n_modes)[0]}
    if warm_start is not None:
        guess = _warm_start_guess(problem, warm_start)
        options["bonmin.cutoff"] = float(warm_start.cost) * (1.0 + 1e-9) + 1e-12
    sol = ocp.solve(params={"x0": problem.x0}, guess=guess, solver="bonmin", options=options,
                    strict=warm_start is None)
    elapsed = time.perf_counter() - start
    modes, u, _ = _decode(problem, sol)
    if warm_start is not None and "INFEASIBLE" in sol.status.upper():  # nothing beats the cutoff
        return trajectory(problem, "minlp (warm start)", warm_start.modes, warm_start.u,
                          "SUCCESS (no solution below the warm start)", elapsed,
                          upper_bound=float(warm_start.cost))
    cost = problem.cost(modes, u)
    if warm_start is None or (sol.success and cost <= warm_start.cost):
        return trajectory(problem, "minlp", modes, u, sol.status, elapsed, upper_bound=cost)
    return trajectory(problem, "minlp (warm start)", warm_start.modes, warm_start.u, sol.status, elapsed,
                      upper_bound=float(warm_start.cost))


def solve_relaxed(problem: SwitchedLQ, upper_bound: float | None = None):
    """The convex relaxation (``w`` in the simplex) of the disaggregated MIQP.

    Returns
    -------
    SwitchedTrajectory
        ``lower_bound`` is the relaxed optimum, a lower bound of the switched
        optimum; ``modes`` are the rounded (argmax) weights and ``u`` the summed
        mode controls, whose simulated ``cost`` is reported as is.
    """
    start = time.perf_counter()
    ub = _upper_bound(problem) if upper_bound is None else float(upper_bound)
    m_x, m_u = big_m_bounds(problem, ub)
    ocp = disaggregated_ocp(problem, m_x, m_u, discrete=False)
    sol = ocp.solve(params={"x0": problem.x0}, guess={"w": np.full(problem.n_modes, 1.0 / problem.n_modes)},
                    solver="ipopt", options={"ipopt.tol": 1e-12})
    modes, u, _ = _decode(problem, sol)
    return trajectory(problem, "relaxed", modes, u, sol.status, time.perf_counter() - start,
                      lower_bound=float(sol.cost))
