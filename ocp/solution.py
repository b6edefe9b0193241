"""The result of :meth:`sensorplan.ocp.problem.OCP.solve`."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sensorplan.models.errors import InputError


@dataclass
class Solution:
    """A solved (or failed, with ``strict=False``) multiple-shooting OCP.

    Attributes
    ----------
    t : ndarray (N+1,)
        Node times (s).
    x : ndarray (N+1, nx)
        States at the nodes.
    u : ndarray (N, nu)
        Piecewise-constant controls, ``u[k]`` on ``[t[k], t[k+1])``.
    T : float
        The horizon (the optimal one when free).
    cost : float
        The NLP objective at the returned point.
    status : str
        The solver's own return status (IPOPT: ``"Solve_Succeeded"``, ...).
    success : bool
        Whether the solver reports success.
    iterations : int
        Solver iterations (-1 when the solver does not report them).
    timings : dict
        Seconds: ``declare_s`` (the declaring calls so far), ``transcribe_s``
        (building the NLP), ``compile_s`` (code generation and compilation, 0
        when cached or not compiled), ``nlpsol_s`` (creating the solver),
        ``build_s`` (their sum; incurred once per build, reported with every
        solve), ``solve_s`` (wall time of the solver call), ``solver_wall_s``
        (the solver's own ``t_wall_total``) and ``function_s`` (its time in
        the NLP's function evaluations).
    solver : str
        The nlpsol plugin that solved it.
    w, lam_x, lam_g : ndarray
        The NLP iterate and its multipliers (to warm-start, or for sensitivities).
    p : ndarray
        The NLP parameter vector (global values, then per-interval rows).
    problem : OCP
        The OCP that was solved.
    time_state : bool
        Whether the NLP carried the horizon as a state (fatrop with a free horizon).
    compiled : bool
        Whether its functions were evaluated from compiled code.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    T: float
    cost: float
    status: str
    success: bool
    iterations: int
    timings: dict
    solver: str
    w: np.ndarray
    p: np.ndarray
    lam_x: np.ndarray = field(repr=False, default=None)
    lam_g: np.ndarray = field(repr=False, default=None)
    problem: object = field(repr=False, default=None)
    time_state: bool = False
    compiled: bool = False

    def sample(self, t_fine) -> tuple[np.ndarray, np.ndarray]:
        """States and controls on a finer time grid.

        The states are re-integrated from the nearest node to the left with the
        OCP's own integrator (for discrete dynamics they are held), the
        controls are held piecewise constant.

        Parameters
        ----------
        t_fine : array (M,)
            Times in ``[t0, t0 + T]`` (s).

        Returns
        -------
        x : ndarray (M, nx)
        u : ndarray (M, nu)
        """
        ocp = self.problem
        t_fine = np.atleast_1d(np.asarray(t_fine, dtype=float))
        span = 1e-9 * max(1.0, abs(self.t[-1]))
        if t_fine.ndim != 1 or np.any(~np.isfinite(t_fine)) or np.any(t_fine < self.t[0] - span) \
                or np.any(t_fine > self.t[-1] + span):
            raise InputError("t_fine", f"expected times in [{self.t[0]}, {self.t[-1]}]")
        dt = self.T / ocp.N
        index = np.clip(np.floor((t_fine - self.t[0]) / dt + 1e-12).astype(int), 0, ocp.N - 1)
        continuous = ocp.continuous
        T = self.T
        xs = np.empty((t_fine.size, ocp.nx))
        for i, (k, t) in enumerate(zip(index, t_fine)):
            h = t - self.t[k]
            if not continuous:
                xs[i] = self.x[k] if h < dt - 1e-12 else self.x[k + 1]
            elif h <= 0:
                xs[i] = self.x[k]
            else:
                xs[i] = ocp.integrate(self.x[k], self.u[k], ocp.node_parameters(self.p, k), self.t[k], h, T)
        return xs, self.u[index]

    def value(self, expr) -> np.ndarray:
        """An expression of the OCP's symbols at the nodes.

        Returns shape (N+1, n) for an expression of states, parameters and time,
        and (N, n) when it involves a control.
        """
        ocp = self.problem
        f, uses_control = ocp.node_function("expr", expr)
        nodes = ocp.N if uses_control else ocp.N + 1
        u = np.vstack([self.u, np.zeros((1, ocp.nu))])
        rows = [np.asarray(f(self.x[k], u[k], ocp.node_parameters(self.p, k), self.t[k], self.T)).ravel()
                for k in range(nodes)]
        return np.array(rows)

    def to_dict(self) -> dict:
        """JSON-ready summary: ``status, success, time (= T), cost, t, x, u, iterations, solve_time_s``."""
        return {"status": self.status, "success": self.success, "solver": self.solver, "time": self.T,
                "cost": self.cost, "iterations": self.iterations, "solve_time_s": self.timings["solve_s"],
                "t": self.t.tolist(), "x": self.x.tolist(), "u": self.u.tolist()}
