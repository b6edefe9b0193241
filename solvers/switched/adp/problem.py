"""A switched optimal control problem as the hybrid ADP learner sees it, (6.1)-(6.2).

Per mode ``nu = 1..E``: discrete dynamics ``x(k+1) = f_nu(x(k), u(k))`` and a
Lagrangian ``L_nu(x, u)``; a terminal cost ``phi(x(N))``; the initial state and
the horizon. The learner only *evaluates* these CasADi functions and their AD
derivatives at states it has visited by simulation (see
:mod:`sensorplan.solvers.switched.adp.hybrid`).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError


@dataclass(frozen=True)
class SwitchedProblem:
    """A discrete-time switched optimal control problem (6.1)-(6.2).

    Attributes
    ----------
    dynamics : tuple of casadi.Function
        ``f_nu(x (n,), u (m,)) -> x_next (n,)``, one per mode.
    stage : tuple of casadi.Function
        ``L_nu(x, u) -> scalar``, one per mode.
    terminal : casadi.Function
        ``phi(x) -> scalar``.
    x0 : ndarray, shape (n,)
    N : int
        Horizon.
    u_max : ndarray, shape (m,), optional
        Symmetric control bounds ``|u_j| <= u_max_j`` (None: unbounded).
    state_box : ndarray, shape (n,), optional
        Typical magnitude of each state: scales the network inputs and bounds the
        random states of the initial fits (None: ``1.2 |x0|``).
    """

    dynamics: tuple
    stage: tuple
    terminal: ca.Function
    x0: np.ndarray
    N: int
    u_max: np.ndarray | None = None
    state_box: np.ndarray | None = None

    def __post_init__(self):
        if len(self.dynamics) != len(self.stage) or len(self.dynamics) == 0:
            raise InputError("dynamics", "expected one dynamics and one stage function per mode")

    @property
    def n_modes(self) -> int:
        return len(self.dynamics)

    @property
    def n_states(self) -> int:
        return self.dynamics[0].size1_in(0)

    @property
    def n_controls(self) -> int:
        return self.dynamics[0].size1_in(1)

    def step(self, mode: int, x, u) -> np.ndarray:
        """``f_mode(x, u)`` with a 1-based mode."""
        return np.asarray(self.dynamics[mode - 1](x, u)).ravel()

    def simulate(self, modes, u, x0=None) -> np.ndarray:
        """States (N+1, n) under 1-based ``modes`` (N,) and controls ``u`` (N, m)."""
        u = np.asarray(u, dtype=float).reshape(len(modes), self.n_controls)
        x = np.empty((len(modes) + 1, self.n_states))
        x[0] = self.x0 if x0 is None else x0
        for k, mode in enumerate(modes):
            x[k + 1] = self.step(int(mode), x[k], u[k])
        return x

    def cost(self, modes, u, x0=None) -> float:
        """The objective (6.1), re-evaluated by simulation from ``x0``."""
        u = np.asarray(u, dtype=float).reshape(len(modes), self.n_controls)
        x = self.simulate(modes, u, x0)
        stage = sum(float(self.stage[int(mode) - 1](x[k], u[k])) for k, mode in enumerate(modes))
        return stage + float(self.terminal(x[-1]))


def from_switched_lq(lq) -> SwitchedProblem:
    """The switched LQ problem (6.15)-(6.17) as a :class:`SwitchedProblem`."""
    x = ca.SX.sym("x", lq.n_states)
    u = ca.SX.sym("u", lq.n_controls)
    dynamics, stage = [], []
    for i in range(lq.n_modes):
        A, B, Q, R = (ca.DM(M) for M in (lq.A[i], lq.B[i], lq.Q[i], lq.R[i]))
        dynamics.append(ca.Function(f"f_{i + 1}", [x, u], [A @ x + B @ u], ["x", "u"], ["x_next"]))
        stage.append(ca.Function(f"L_{i + 1}", [x, u], [ca.bilin(Q, x, x) + ca.bilin(R, u, u)],
                                 ["x", "u"], ["L"]))
    terminal = ca.Function("phi", [x], [ca.bilin(ca.DM(lq.Pf), x, x)], ["x"], ["phi"])
    return SwitchedProblem(tuple(dynamics), tuple(stage), terminal, np.array(lq.x0, dtype=float), lq.N)


def from_model(model) -> SwitchedProblem:
    """A switched model with ``dynamics(mode)``, ``stage_cost(mode)``, ``terminal_cost()``,
    ``x0``, ``N`` and ``u_max`` (e.g. :class:`sensorplan.models.switched_nonlinear.SwitchedSensor`)."""
    modes = range(1, model.n_modes + 1)
    return SwitchedProblem(tuple(model.dynamics(i) for i in modes), tuple(model.stage_cost(i) for i in modes),
                           model.terminal_cost(), np.asarray(model.x0, dtype=float), int(model.N),
                           None if model.u_max is None else np.asarray(model.u_max, dtype=float),
                           getattr(model, "state_box", None))
