"""A nonlinear switched problem with no Riccati solution: a two-mode mobile sensor.

A mobile sensor with discrete kinematic unicycle motion (cf. (2.11)-(2.12))
approaches a target at ``p_t`` and chooses, at every step and at no switching
cost, between two sensing modes (Section 6.1, assumption (i)):

* mode 1, *fast / coarse*: full speed, a wide but low-quality detection
  footprint (``pi_1 = 0.5``, ``ell_1 = 2.0 m``);
* mode 2, *slow / precise*: speed scaled by ``s_2 = 0.4`` (the platform slows
  down to sense), a narrow high-quality footprint (``pi_2 = 1.0``, ``ell_2 = 0.7 m``).

State ``q = [x, y, theta]`` (m, m, rad), control ``u = [v, w]`` (m/s, rad/s),
``|v| <= V_MAX``, ``|w| <= W_MAX``, step ``dt`` (s):

    q(k+1) = q(k) + dt [s_nu v cos(theta), s_nu v sin(theta), w]          (mode nu)

Lagrangian (nonlinear in the state through a Gaussian detection quality):

    L_nu(q, u) = dt [1 - pi_nu exp(-rho^2 / (2 ell_nu^2)) + r_v v^2 + r_w w^2],
    rho^2 = |[x, y] - p_t|^2,

and terminal cost ``phi(q) = w_f rho^2``. Far from the target the coarse mode
is cheaper and faster; near it the precise mode is: the optimal mode sequence
switches once, from 1 to 2, at an instant that depends on the path.

All numbers are ours (the dissertation gives no nonlinear example); the
defaults: ``dt = 0.25 s``, ``N = 20``, ``q0 = [0, 0, pi/4]`` (heading 45 degrees off the
target direction, so that zero control is not a symmetric critical point), ``p_t = [3, 0]``, ``V_MAX = 1``, ``W_MAX = 1``,
``r_v = 0.05``, ``r_w = 0.02``, ``w_f = 0.2``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.validation import as_array, positive_int


@dataclass(frozen=True)
class SwitchedSensor:
    """The two-mode mobile sensor (see module docstring), a :class:`sensorplan.models.switched.SwitchedProblem`;
    1-based modes, sampling time ``dt`` (s)."""

    dt: float = 0.25
    N: int = 20
    q0: tuple = (0.0, 0.0, np.pi / 4)
    target: tuple = (3.0, 0.0)
    speed: tuple = (1.0, 0.4)
    quality: tuple = (0.5, 1.0)
    footprint: tuple = (2.0, 0.7)
    r_v: float = 0.05
    r_w: float = 0.02
    w_f: float = 0.2
    v_max: float = 1.0
    w_max: float = 1.0

    def __post_init__(self):
        positive_int("N", self.N)
        as_array("q0", self.q0, shape=(3,))
        as_array("target", self.target, shape=(2,))

    n_modes = 2
    n_states = 3
    n_controls = 2

    @property
    def x0(self) -> np.ndarray:
        return np.array(self.q0, dtype=float)

    @property
    def state_box(self) -> np.ndarray:
        """Typical state magnitudes (m, m, rad): the workspace around start and target."""
        reach = 1.5 * max(np.linalg.norm(np.subtract(self.target, self.q0[:2])), 1.0)
        return np.array([reach, reach, np.pi])

    @property
    def u_max(self) -> np.ndarray:
        return np.array([self.v_max, self.w_max])

    def _symbols(self):
        return ca.SX.sym("q", 3), ca.SX.sym("u", 2)

    def range_squared(self, q):
        """``rho^2 = |[x, y] - p_t|^2`` (m^2)."""
        return ca.sumsqr(q[:2] - ca.DM(self.target))

    def dynamics(self, mode: int) -> ca.Function:
        """``f_mode(q, u) -> q_next`` (1-based mode)."""
        q, u = self._symbols()
        s = self.speed[mode - 1]
        q_next = q + self.dt * ca.vertcat(s * u[0] * ca.cos(q[2]), s * u[0] * ca.sin(q[2]), u[1])
        return ca.Function(f"f_{mode}", [q, u], [q_next], ["q", "u"], ["q_next"])

    def stage_cost(self, mode: int) -> ca.Function:
        """``L_mode(q, u)``: missed-detection rate plus control effort, times ``dt``."""
        q, u = self._symbols()
        i = mode - 1
        detect = self.quality[i] * ca.exp(-self.range_squared(q) / (2 * self.footprint[i] ** 2))
        L = self.dt * (1 - detect + self.r_v * u[0] ** 2 + self.r_w * u[1] ** 2)
        return ca.Function(f"L_{mode}", [q, u], [L], ["q", "u"], ["L"])

    def terminal_cost(self) -> ca.Function:
        """``phi(q) = w_f rho^2``."""
        q, _ = self._symbols()
        return ca.Function("phi", [q], [self.w_f * self.range_squared(q)], ["q"], ["phi"])
