"""Reference solutions of a nonlinear switched problem by multiple shooting over modes.

Two references for problems without a Riccati solution (used to judge hybrid
ADP, Section 6.3's closing remark):

* :func:`enumerate_modes`: every mode sequence with at most ``max_switches``
  switches, each solved as a smooth NLP (multiple shooting,
  :class:`sensorplan.ocp.problem.OCP`, IPOPT); the best is the reference.
  With ``max_switches = N - 1`` this is the exhaustive enumeration.
* :func:`minlp`: the mode as a binary control ``w`` (two modes: dynamics
  ``(1 - w) f_1 + w f_2``, cost ``(1 - w) L_1 + w L_2``), solved by bonmin
  (B-BB; the problem is nonconvex, so bonmin's answer is a heuristic upper bound).

The model is a :class:`sensorplan.models.switched.SwitchedProblem` with control
bounds ``u_max`` and a sampling time ``dt`` (s) (e.g.
:class:`sensorplan.models.switched_nonlinear.SwitchedSensor`).
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError, SolverError
from sensorplan.ocp.problem import OCP


@dataclass
class ReferenceSolution:
    """Best solution found: 1-based modes (N,), controls (N, m), states (N+1, n), cost, and bookkeeping."""

    modes: np.ndarray
    u: np.ndarray
    x: np.ndarray
    cost: float
    method: str
    n_solves: int
    solve_time_s: float


def _mode_sequences(N: int, n_modes: int, max_switches: int):
    """All 1-based mode sequences of length N with at most ``max_switches`` switches."""
    for n_switch in range(min(max_switches, N - 1) + 1):
        for instants in itertools.combinations(range(1, N), n_switch):
            bounds = (0, *instants, N)
            for labels in itertools.product(range(1, n_modes + 1), repeat=n_switch + 1):
                if any(a == b for a, b in zip(labels, labels[1:])):
                    continue
                seq = np.empty(N, dtype=int)
                for lab, a, b in zip(labels, bounds, bounds[1:]):
                    seq[a:b] = lab
                yield seq


def _fixed_mode_ocp(model) -> OCP:
    """OCP over (q, u) whose mode is a per-interval parameter ``onehot`` ((N, E) at solve time)."""
    ocp = OCP(N=model.N, T=model.N * model.dt)
    q = ocp.state("q", model.n_states)
    u = ocp.control("u", model.n_controls)
    weights = ocp.parameter("onehot", model.n_modes, grid="control")
    x0 = ocp.parameter("x0", model.n_states)
    ocp.set_discrete(sum(weights[e] * model.dynamics(e + 1)(q, u) for e in range(model.n_modes)))
    ocp.add_stage_cost(sum(weights[e] * model.stage_cost(e + 1)(q, u) for e in range(model.n_modes)))
    ocp.add_terminal_cost(model.terminal_cost()(q))
    ocp.subject_to_initial(q == x0)
    ocp.set_bounds(u, -model.u_max, model.u_max)
    return ocp


def _guesses(model):
    """Initial guesses: straight ahead at half speed, and turning each way."""
    m = model.n_controls
    out = []
    for turn in (0.0, -0.5, 0.5):
        u = np.zeros((model.N, m))
        u[:, 0] = 0.5 * model.u_max[0]
        if m > 1:
            u[:, 1] = turn * model.u_max[1]
        out.append({"u": u, "q": np.tile(model.x0, (model.N + 1, 1))})
    return out


def enumerate_modes(model, max_switches: int = 2) -> ReferenceSolution:
    """Best multiple-shooting solution over all mode sequences with <= ``max_switches`` switches.

    Each sequence is solved from the guesses of :func:`_guesses` (the NLPs are
    nonconvex); failed solves are skipped, and if none succeeds a SolverError is raised.
    """
    if max_switches < 0:
        raise InputError("max_switches", "must be >= 0")
    ocp = _fixed_mode_ocp(model)
    best, n_solves, start = None, 0, time.perf_counter()
    for seq in _mode_sequences(model.N, model.n_modes, max_switches):
        onehot = np.eye(model.n_modes)[seq - 1]
        for guess in _guesses(model):
            sol = ocp.solve(params={"onehot": onehot, "x0": model.x0}, guess=guess, strict=False)
            n_solves += 1
            if sol.success and (best is None or sol.cost < best.cost):
                best = ReferenceSolution(seq.copy(), sol.u, sol.x, float(sol.cost), "enumeration", 0, 0.0)
    if best is None:
        raise SolverError("ipopt", "no sequence solved", "enumeration over modes found no feasible solution")
    best.n_solves, best.solve_time_s = n_solves, time.perf_counter() - start
    return best


def minlp(model, options: dict | None = None) -> ReferenceSolution:
    """Bonmin on the two-mode problem with the mode as a binary control (see module docstring)."""
    if model.n_modes != 2:
        raise InputError("n_modes", "the MINLP reference is written for two modes")
    ocp = OCP(N=model.N, T=model.N * model.dt)
    q = ocp.state("q", model.n_states)
    u = ocp.control("u", model.n_controls)
    w = ocp.control("w", 1, discrete=True)
    ocp.set_discrete((1 - w) * model.dynamics(1)(q, u) + w * model.dynamics(2)(q, u))
    ocp.add_stage_cost((1 - w) * model.stage_cost(1)(q, u) + w * model.stage_cost(2)(q, u))
    ocp.add_terminal_cost(model.terminal_cost()(q))
    ocp.subject_to_initial(q == ca.DM(model.x0))
    ocp.set_bounds(u, -model.u_max, model.u_max)
    ocp.set_bounds(w, 0, 1)
    start = time.perf_counter()
    sol = ocp.solve(guess=_guesses(model)[0], solver="bonmin", options=options)
    modes = 1 + np.rint(np.asarray(sol.u)[:, -1]).astype(int)
    return ReferenceSolution(modes, np.asarray(sol.u)[:, :-1], sol.x, float(sol.cost), "bonmin", 1,
                             time.perf_counter() - start)
