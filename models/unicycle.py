"""Unicycle robots of Lu (Duke 2014): the second-order unicycle of problem 1
(the missing (2.4), see docs/deviations.md, (2.4)) and the discrete kinematic unicycle
(2.11)-(2.12) of the EKF planner.

Second-order unicycle (2.4), continuous time, SI units:

    state   x = [x, y, theta, v]   (m, m, rad, m/s)
    control u = [a, w]             (m/s^2, rad/s)
    xdot = v cos(theta),  ydot = v sin(theta),  thetadot = w,  vdot = a

with the bounds of section 5.1: ``|a| < A_MAX``, ``|v| < V_MAX``,
``|w| < W_MAX`` (the print writes rad/s^2 for ``w``; it is an angular rate,
rad/s).

Discrete unicycle (2.11)-(2.12), time step ``dt`` (s):

    q = [x_r, y_r, theta_r],  u = [v_r, w_r]
    q(k+1) = q(k) + B_r(k) u(k),
    B_r(k) = [[cos(theta_r) dt, 0], [sin(theta_r) dt, 0], [0, dt]]

Its state Jacobian is (4.99), its control Jacobian is ``B_r`` itself.

Every model is a CasADi :class:`casadi.Function` with named inputs and
outputs; derivatives come from CasADi AD. The hand-written closed forms
(``*_closed_form``) exist only to be checked against AD and finite
differences (``sensorplan verify unicycle``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.integrators import rk4
from sensorplan.models.validation import positive_int

#: Acceleration bound ``|a| < A_MAX`` of section 5.1 (m/s^2).
A_MAX = 5.0
#: Speed bound ``|v| < V_MAX`` of section 5.1 (m/s).
V_MAX = 2.0
#: Turn-rate bound ``|w| < W_MAX`` of section 5.1 (rad/s).
W_MAX = math.pi / 10
#: Final time of the simulations of section 5.1 (s); ``t0 = 0``.
T_FINAL = 20.0

STATE_NAMES = ("x", "y", "theta", "v")
CONTROL_NAMES = ("a", "w")
NX = 4
NU = 2


def ode_rhs(x, u):
    """Right-hand side of the second-order unicycle (2.4).

    Parameters
    ----------
    x : casadi.SX | casadi.MX | casadi.DM, shape (4, 1)
        ``[x, y, theta, v]`` in m, m, rad, m/s.
    u : shape (2, 1)
        ``[a, w]`` in m/s^2, rad/s.

    Returns
    -------
    xdot : shape (4, 1)
    """
    theta, v = x[2], x[3]
    return ca.vertcat(v * ca.cos(theta), v * ca.sin(theta), u[1], u[0])


def ode() -> ca.Function:
    """The ODE (2.4) as ``Function('unicycle_ode', [x, u], [xdot])``."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    return ca.Function("unicycle_ode", [x, u], [ode_rhs(x, u)], ["x", "u"], ["xdot"])


def ode_jacobians() -> ca.Function:
    """``Function('unicycle_ode_jac', [x, u], [A, B])``: A = d xdot/dx (4x4), B = d xdot/du (4x2), by AD."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    xdot = ode_rhs(x, u)
    return ca.Function("unicycle_ode_jac", [x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
                       ["x", "u"], ["A", "B"])


def ode_jacobians_closed_form(x, u):
    """Hand-written A = d xdot/dx and B = d xdot/du of (2.4), numpy arrays (4x4), (4x2)."""
    theta, v = float(x[2]), float(x[3])
    c, s = math.cos(theta), math.sin(theta)
    A = np.array([[0.0, 0.0, -v * s, c],
                  [0.0, 0.0, v * c, s],
                  [0.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    return A, B


def rk4_step(substeps: int = 1) -> ca.Function:
    """RK4 discretisation of (2.4): ``Function('unicycle_rk4', [x0, u, dt], [xf])``.

    The control is held constant over the step of ``dt`` seconds, which is
    divided into ``substeps`` classical RK4 steps.
    """
    substeps = positive_int("substeps", substeps)
    x = ca.SX.sym("x0", NX)
    u = ca.SX.sym("u", NU)
    dt = ca.SX.sym("dt")
    xf, _ = rk4(lambda xk, _t: (ode_rhs(xk, u), 0), x, dt, substeps)
    return ca.Function("unicycle_rk4", [x, u, dt], [xf], ["x0", "u", "dt"], ["xf"])


def discrete_rhs(q, u, dt):
    """The discrete unicycle (2.11)-(2.12): ``q + B_r(q) u``.

    Parameters
    ----------
    q : shape (3, 1)
        ``[x_r, y_r, theta_r]`` in m, m, rad.
    u : shape (2, 1)
        ``[v_r, w_r]`` in m/s, rad/s.
    dt : float
        Time step (s); (2.12) holds it inside ``B_r``.
    """
    theta = q[2]
    return ca.vertcat(q[0] + ca.cos(theta) * dt * u[0], q[1] + ca.sin(theta) * dt * u[0], q[2] + dt * u[1])


def discrete() -> ca.Function:
    """``Function('unicycle_discrete', [q, u, dt], [q_next])``, (2.11)-(2.12)."""
    q = ca.SX.sym("q", 3)
    u = ca.SX.sym("u", 2)
    dt = ca.SX.sym("dt")
    return ca.Function("unicycle_discrete", [q, u, dt], [discrete_rhs(q, u, dt)], ["q", "u", "dt"], ["q_next"])


def discrete_jacobians() -> ca.Function:
    """``Function('unicycle_discrete_jac', [q, u, dt], [Phi_r, B_r])`` by AD: (4.99) and (2.12)."""
    q = ca.SX.sym("q", 3)
    u = ca.SX.sym("u", 2)
    dt = ca.SX.sym("dt")
    q_next = discrete_rhs(q, u, dt)
    return ca.Function("unicycle_discrete_jac", [q, u, dt], [ca.jacobian(q_next, q), ca.jacobian(q_next, u)],
                       ["q", "u", "dt"], ["Phi_r", "B_r"])


def discrete_jacobians_closed_form(q, u, dt):
    """Hand-written ``Phi_r`` (4.99) (3x3) and ``B_r`` (2.12) (3x2), numpy arrays."""
    theta, v = float(q[2]), float(u[0])
    c, s = math.cos(theta), math.sin(theta)
    phi = np.array([[1.0, 0.0, -s * v * dt],
                    [0.0, 1.0, c * v * dt],
                    [0.0, 0.0, 1.0]])
    b = np.array([[c * dt, 0.0], [s * dt, 0.0], [0.0, dt]])
    return phi, b


@dataclass(frozen=True)
class Bounds:
    """Actuator and speed limits of the second-order unicycle, section 5.1 by default.

    ``|a| <= a_max`` (m/s^2), ``|v| <= v_max`` (m/s), ``|w| <= w_max`` (rad/s). The print
    states strict bounds (``|a| < 5``); an optimiser needs closed sets, so the toolkit
    imposes the closed ones. ``inf`` removes a bound; :meth:`none` removes all three
    (the setting of the stability proof of the IP controller).
    """

    a_max: float = A_MAX  #: m/s^2
    v_max: float = V_MAX  #: m/s
    w_max: float = W_MAX  #: rad/s

    def __post_init__(self):
        for name in ("a_max", "v_max", "w_max"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or math.isnan(value) or value <= 0:
                raise InputError(f"bounds.{name}", f"expected a positive number or inf, got {value!r}")

    @staticmethod
    def none() -> "Bounds":
        """No bounds at all."""
        return Bounds(math.inf, math.inf, math.inf)
