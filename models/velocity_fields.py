"""The camera-intruder world of Sec. 5.2: four velocity fields, targets (2.6),
measurements (2.5) inside the FOV, two zoom levels.

The dissertation does not give the fields (see docs/deviations.md, Sec. 5.2); these are four smooth,
distinct fields on the workspace ``W = [0, 20] x [0, 20]`` m, speeds ~1 m/s:

``f1`` eastward stream with a sinusoidal meander
    ``(1, 0.4 sin(2 pi x / 20))``, targets enter at the left edge;
``f2`` northward stream with a meander
    ``(0.4 sin(2 pi y / 20), 1)``, targets enter at the bottom edge;
``f3`` counter-clockwise vortex about (10, 10)
    ``tanh(r / 3) (-(y - 10), x - 10) / r``, targets start at radius 3-8 m;
``f4`` south-west drift bending south
    ``(-0.8 + 0.2 cos(2 pi y / 20), -0.6 - 0.2 sin(2 pi x / 20))``, targets
    enter at the top and right edges.

Targets follow ``xdot = f_i(x)`` (2.6), Euler steps of ``dt``; a target leaves
when it exits ``W`` or after ``max_steps``.  A measurement (2.5)
``(y, z) = (x + n_x, f_i(x) + n_v)`` exists only while ``x`` is in the FOV,
with zoom-dependent ``Sigma_x(l) = sigma_x(l)^2 I``, ``Sigma_v(l) = sigma_v(l)^2 I``
and ``Sigma(1) < Sigma(2)`` ((2.5) prints zero covariances; see docs/deviations.md, (2.5)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorplan.models.errors import InputError

__all__ = [
    "WORKSPACE",
    "N_FIELDS",
    "velocity",
    "ZoomLevel",
    "ZOOM_LEVELS",
    "Trajectory",
    "simulate_trajectory",
    "sample_start",
    "measure",
]

WORKSPACE = (0.0, 20.0, 0.0, 20.0)  # x_min, x_max, y_min, y_max [m]
N_FIELDS = 4
_TWO_PI_W = 2.0 * np.pi / 20.0


def velocity(field: int, x) -> np.ndarray:
    """Velocity ``f_field(x)`` [m/s] of field 0..3 (f1..f4) at positions ``x`` (..., 2)."""
    x = np.asarray(x, dtype=float)
    px, py = x[..., 0], x[..., 1]
    if field == 0:
        return np.stack([np.ones_like(px), 0.4 * np.sin(_TWO_PI_W * px)], axis=-1)
    if field == 1:
        return np.stack([0.4 * np.sin(_TWO_PI_W * py), np.ones_like(py)], axis=-1)
    if field == 2:
        dx, dy = px - 10.0, py - 10.0
        r = np.hypot(dx, dy)
        # tanh(r/3)/r -> 1/3 at r = 0: the field is smooth through the centre.
        scale = np.where(r > 1e-9, np.tanh(r / 3.0) / np.where(r > 1e-9, r, 1.0), 1.0 / 3.0)
        return np.stack([-dy * scale, dx * scale], axis=-1)
    if field == 3:
        return np.stack([-0.8 + 0.2 * np.cos(_TWO_PI_W * py), -0.6 - 0.2 * np.sin(_TWO_PI_W * px)], axis=-1)
    raise InputError("field", f"expected 0..{N_FIELDS - 1}, got {field!r}")


@dataclass(frozen=True)
class ZoomLevel:
    """One camera zoom level: FOV size [m] and measurement noise std (2.5)."""

    lx: float
    ly: float
    sigma_x: float  # position noise std [m]
    sigma_v: float  # velocity noise std [m/s]


# Level 1 zooms in: small FOV, small noise; level 2: wide FOV, larger noise.
ZOOM_LEVELS = (ZoomLevel(5.0, 5.0, 0.1, 0.1), ZoomLevel(10.0, 10.0, 0.3, 0.3))


@dataclass(frozen=True)
class Trajectory:
    """True states of one target: positions (T, 2) [m], velocities (T, 2) [m/s], its field."""

    positions: np.ndarray
    velocities: np.ndarray
    field: int


def sample_start(field: int, rng) -> np.ndarray:
    """A start position typical of the field (see module docstring)."""
    u = rng.uniform(2.0, 18.0)
    if field == 0:
        return np.array([0.0, u])
    if field == 1:
        return np.array([u, 0.0])
    if field == 2:
        r, a = rng.uniform(3.0, 8.0), rng.uniform(0, 2 * np.pi)
        return np.array([10.0 + r * np.cos(a), 10.0 + r * np.sin(a)])
    if field == 3:
        return np.array([20.0, u]) if rng.uniform() < 0.5 else np.array([u, 20.0])
    raise InputError("field", f"expected 0..{N_FIELDS - 1}, got {field!r}")


def _inside(x) -> bool:
    x0, x1, y0, y1 = WORKSPACE
    return x0 <= x[0] <= x1 and y0 <= x[1] <= y1


def simulate_trajectory(field: int, rng, dt: float = 1.0, max_steps: int = 30, start=None) -> Trajectory:
    """Euler integration of (2.6) until the target leaves ``W`` or ``max_steps``."""
    x = sample_start(field, rng) if start is None else np.asarray(start, float)
    pos, vel = [], []
    for _ in range(max_steps):
        if not _inside(x):
            break
        v = velocity(field, x)
        pos.append(x)
        vel.append(v)
        x = x + v * dt
    return Trajectory(np.array(pos).reshape(-1, 2), np.array(vel).reshape(-1, 2), field)


def measure(x, v, rect, zoom: ZoomLevel, rng):
    """Measurement (2.5) of a target at ``x`` with velocity ``v`` if inside the FOV ``rect``.

    ``rect = (x, y, lx, ly)``.  Returns ``(y, z)`` or ``None`` (empty measurement).
    """
    rx, ry, lx, ly = rect
    if not (rx <= x[0] <= rx + lx and ry <= x[1] <= ry + ly):
        return None
    y = np.asarray(x, float) + zoom.sigma_x * rng.standard_normal(2)
    z = np.asarray(v, float) + zoom.sigma_v * rng.standard_normal(2)
    return y, z
