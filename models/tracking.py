"""Models of problem 3 (section 2.3, 4.6, 5.3): target, robot, odometry, range-bearing sensor.

Joint state (4.95), 7-dimensional (robot 3 + target 4; see docs/deviations.md, (4.107)):

    q = [x_r, y_r, theta_r, x_t, y_t, xdot_t, ydot_t]   (m, m, rad, m, m, m/s, m/s)

- target: constant velocity (2.10) with (5.8) ``Phi_t`` and (5.9) ``Q_t``
  (``G = I``), white acceleration of intensity ``sigma^2``;
- robot: the discrete unicycle (2.11)-(2.12) of :mod:`sensorplan.models.unicycle`
  (reused, not duplicated), control ``u_r = [v_r, w_r]`` (m/s, rad/s);
- odometry (2.13): ``z_r = u_r + v_r``, ``v_r ~ N(0, Q_r)``; it is the EKF's
  control input (see docs/deviations.md, (4.101)), its noise enters as ``B_r Q_r B_r^T`` (4.106);
- range and bearing (2.14)-(2.15) of a point ``p`` (target or landmark):
  ``[||p - x_r||, atan2(p_y - y_r, p_x - x_r) - theta_r]`` plus ``N(0, R)``,
  available only when ``p`` lies in the sector FOV ``S(q_r)``.

Parameters of section 5.3 are in :class:`TrackingParameters`.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sensorplan.models.angles import wrap_angle
from sensorplan.models.unicycle import discrete_rhs

NQ = 7
ROBOT = slice(0, 3)
TARGET = slice(3, 7)
TARGET_POSITION = slice(3, 5)


@dataclass(frozen=True)
class TrackingParameters:
    """Section 5.3 defaults (SI units).

    ``range_std`` is 3% of ``gamma`` (the print's rule; its ``R_t`` number 81e-4
    corresponds to 3% of 3 m rather than of 2.5 m, see docs/deviations.md),
    ``bearing_std = pi/36``. Odometry: 2% of ``v_max`` and ``pi/180`` rad/s,
    ``Q_r = diag(36, 3.05) 1e-4``. Landmarks share the target's noise.
    """

    dt: float = 0.2
    alpha: float = math.pi / 6
    gamma: float = 2.5
    v_max: float = 3.0
    w_max: float = 0.5
    sigma: float = 0.5
    workspace: float = 50.0  # W = [-workspace, workspace]^2
    odometry_speed_std: float = 0.02 * 3.0
    odometry_turn_std: float = math.pi / 180
    bearing_std: float = math.pi / 36
    range_fraction: float = 0.03

    @property
    def range_std(self) -> float:
        return self.range_fraction * self.gamma

    @property
    def Q_r(self) -> np.ndarray:
        """Odometry noise covariance (2.13), 2x2."""
        return np.diag([self.odometry_speed_std**2, self.odometry_turn_std**2])

    @property
    def R_t(self) -> np.ndarray:
        """Range-bearing noise covariance (2.14)-(2.15), 2x2."""
        return np.diag([self.range_std**2, self.bearing_std**2])


def target_transition(dt: float) -> np.ndarray:
    """``Phi_t`` of the constant-velocity target (5.8), 4x4."""
    phi = np.eye(4)
    phi[0, 2] = phi[1, 3] = dt
    return phi


def target_noise(dt: float, sigma: float) -> np.ndarray:
    """``Q_t`` (5.9), 4x4: white acceleration of std ``sigma`` (m/s^(3/2))."""
    s2 = sigma**2
    a, b, c = dt**3 * s2 / 3.0, dt**2 * s2 / 2.0, dt * s2
    return np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])


def joint_motion_rhs(q, u, dt):
    """Joint propagation (4.97): robot by (2.11)-(2.12), target by (5.8); noise-free part."""
    return ca.vertcat(discrete_rhs(q[ROBOT], u, dt), ca.mtimes(ca.DM(target_transition(dt)), q[TARGET]))


def range_bearing_rhs(robot, point):
    """Noise-free range-bearing ``[rho, theta]`` of ``point`` (2) seen from ``robot`` (3), (2.14).

    The bearing is not wrapped here (AD of atan2 is smooth); innovations are
    wrapped to (-pi, pi] by the filter.
    """
    d = point - robot[0:2]
    return ca.vertcat(ca.sqrt(ca.dot(d, d)), ca.atan2(d[1], d[0]) - robot[2])


@functools.lru_cache(maxsize=None)
def joint_motion(dt: float) -> ca.Function:
    """``Function('joint_motion', [q, u], [q_next, Phi, B])``: (4.97), Phi = (4.98) and d/du, by AD."""
    q = ca.SX.sym("q", NQ)
    u = ca.SX.sym("u", 2)
    q_next = joint_motion_rhs(q, u, dt)
    return ca.Function("joint_motion", [q, u], [q_next, ca.jacobian(q_next, q), ca.jacobian(q_next, u)],
                       ["q", "u"], ["q_next", "Phi", "B"])


@functools.lru_cache(maxsize=None)
def target_measurement() -> ca.Function:
    """``Function('h_t', [q], [z, H])``: range-bearing of the target (2.14), H = dz/dq (2x7) by AD."""
    q = ca.SX.sym("q", NQ)
    z = range_bearing_rhs(q[ROBOT], q[TARGET_POSITION])
    return ca.Function("h_t", [q], [z, ca.jacobian(z, q)], ["q"], ["z", "H"])


@functools.lru_cache(maxsize=None)
def landmark_measurement() -> ca.Function:
    """``Function('h_l', [q, landmark], [z, H])``: range-bearing of a landmark (2.15), H (2x7) by AD."""
    q = ca.SX.sym("q", NQ)
    landmark = ca.SX.sym("landmark", 2)
    z = range_bearing_rhs(q[ROBOT], landmark)
    return ca.Function("h_l", [q, landmark], [z, ca.jacobian(z, q)], ["q", "landmark"], ["z", "H"])


def range_bearing_jacobian_closed_form(robot, point) -> np.ndarray:
    """Hand-written d[rho, theta]/d[x_r, y_r, theta_r, p_x, p_y], 2x5 (corrected (4.107)).

    The print's range rows carry a spurious factor 2 and its bearing rows omit
    the position derivatives; the correct rows are
    ``d rho = [-dx, -dy, 0, dx, dy] / rho`` and
    ``d theta = [dy, -dx, -rho^2, -dy, dx] / rho^2`` with ``d = p - x_r``.
    """
    dx, dy = float(point[0] - robot[0]), float(point[1] - robot[1])
    rho2 = dx * dx + dy * dy
    rho = math.sqrt(rho2)
    return np.array([[-dx / rho, -dy / rho, 0.0, dx / rho, dy / rho],
                     [dy / rho2, -dx / rho2, -1.0, -dy / rho2, dx / rho2]])


def in_fov(robot, points, alpha: float, gamma: float) -> np.ndarray:
    """Which ``points`` (n x 2) lie in the sector FOV ``S(robot)`` (closed sector), bool (n,)."""
    points = np.atleast_2d(points)
    d = points - np.asarray(robot[:2])[None, :]
    rho = np.hypot(d[:, 0], d[:, 1])
    bearing = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - robot[2])
    return (rho <= gamma) & (np.abs(bearing) <= 0.5 * alpha)


def sample_range_bearing(robot, points, R: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Noisy range-bearing measurements (n x 2) of ``points`` (n x 2), bearings wrapped."""
    points = np.atleast_2d(points)
    d = points - np.asarray(robot[:2])[None, :]
    z = np.column_stack([np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0]) - robot[2]])
    z = z + rng.standard_normal((len(points), 2)) @ np.linalg.cholesky(R).T
    z[:, 1] = wrap_angle(z[:, 1])
    return z


def sample_odometry(u, Q_r: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Odometry reading (2.13) ``z_r = u_r + v_r``."""
    return np.asarray(u, dtype=float) + np.linalg.cholesky(Q_r) @ rng.standard_normal(2)


def landmark_grid(spacing: float, half_width: float) -> np.ndarray:
    """Landmarks on a square grid of ``spacing`` over ``[-half_width, half_width]^2`` (m x 2).

    The print places ``L`` landmarks without giving them; this grid is our
    choice (docs/deviations.md).
    """
    ticks = np.arange(-half_width, half_width + 1e-9, spacing)
    gx, gy = np.meshgrid(ticks, ticks)
    return np.column_stack([gx.ravel(), gy.ravel()])
