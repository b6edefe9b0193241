"""The per-mode CasADi functions of a switched problem, built once for the hybrid ADP learner.

The problem itself is a :class:`sensorplan.models.switched.SwitchedProblem` (6.1)-(6.2)
(e.g. :class:`~sensorplan.models.switched.SwitchedLQ`,
:class:`~sensorplan.models.switched_nonlinear.SwitchedSensor`). The learner only
*evaluates* its functions and their AD derivatives at states it has visited by
simulation (see :mod:`sensorplan.solvers.switched.adp.hybrid`); :func:`mode_functions`
builds every function once, and :class:`ModeFunctions` simulates and costs rollouts with them.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.switched import SwitchedProblem


@dataclass(frozen=True)
class ModeFunctions:
    """The functions of one :class:`~sensorplan.models.switched.SwitchedProblem`, 0-based tuples.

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


def mode_functions(problem: SwitchedProblem) -> ModeFunctions:
    """Build every function of ``problem`` once."""
    modes = range(1, problem.n_modes + 1)
    u_max, box = problem.u_max, problem.state_box
    return ModeFunctions(tuple(problem.dynamics(i) for i in modes), tuple(problem.stage_cost(i) for i in modes),
                         problem.terminal_cost(), np.array(problem.x0, dtype=float), int(problem.N),
                         None if u_max is None else np.asarray(u_max, dtype=float),
                         None if box is None else np.asarray(box, dtype=float))
