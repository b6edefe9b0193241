"""FOV planning strategies of Sec. 5.2: DP-GP EKL (Sec. 4.5), MI, Heuristic, Random.

Each strategy maps the transient particle sets ``P_ji(k+1^-)`` of the targets
to a FOV ``(x, y, lx, ly)`` and a zoom level (0-based index into
``ZOOM_LEVELS``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.expected_kl import KLPrecomputation
from sensorplan.models.velocity_fields import WORKSPACE, ZoomLevel
from sensorplan.solvers.camera.coverage import best_zoom_rectangle
from sensorplan.solvers.camera.particle_filter import ParticleSet, particle_information_levels

__all__ = ["FovChoice", "plan_ekl", "plan_mi", "plan_heuristic", "plan_random", "STRATEGIES"]

STRATEGIES = ("dpgp-ekl", "mi", "heuristic", "random")


@dataclass(frozen=True)
class FovChoice:
    rect: tuple[float, float, float, float]
    level: int


def _points(sets: Sequence[ParticleSet]) -> np.ndarray:
    return np.concatenate([ps.positions.reshape(-1, 2) for ps in sets]) if sets else np.zeros((0, 2))


def _centred(centre, zoom: ZoomLevel, level: int) -> FovChoice:
    return FovChoice((float(centre[0]) - zoom.lx / 2, float(centre[1]) - zoom.ly / 2, zoom.lx, zoom.ly), level)


def _search(points, weights_per_level, zooms: Sequence[ZoomLevel], fallback) -> FovChoice:
    if points.shape[0] == 0:
        return fallback
    choice = best_zoom_rectangle(points, weights_per_level, [(z.lx, z.ly) for z in zooms])
    if choice.weight <= 0:
        return fallback
    zoom = zooms[choice.level]
    return FovChoice((choice.x, choice.y, zoom.lx, zoom.ly), choice.level)


def plan_ekl(sets: Sequence[ParticleSet], pres: Sequence[KLPrecomputation], zooms: Sequence[ZoomLevel], fallback) -> FovChoice:
    """Maximise the Monte Carlo DP-GP expected KL (4.61) over FOV position and zoom (4.85)-(4.86)."""
    if not sets:
        return fallback
    per_set = [particle_information_levels(ps, pres, [z.sigma_v**2 for z in zooms]) for ps in sets]
    weights = [np.concatenate([info[level].ravel() for info in per_set]) for level in range(len(zooms))]
    return _search(_points(sets), weights, zooms, fallback)


def plan_mi(sets: Sequence[ParticleSet], zooms: Sequence[ZoomLevel], fallback) -> FovChoice:
    """Greedy mutual information of each target's position estimate and the next measurement.

    With the particle covariance ``C_j`` of target ``j`` and position noise
    ``Sigma_x(l)``, a measurement carries ``1/2 ln det(I + C_j Sigma_x^{-1})``
    (Gaussian approximation); each particle is weighted by its probability, so
    the rectangle search maximises ``sum_j P(target j in FOV) MI_j``.
    """
    covs = [_particle_cov(ps) for ps in sets]  # the same at every zoom level
    weights = []
    for z in zooms:
        per = [ps.weights.ravel() * (0.5 * np.linalg.slogdet(np.eye(2) + cov / z.sigma_x**2)[1])
               for ps, cov in zip(sets, covs)]
        weights.append(np.concatenate(per) if per else np.zeros(0))
    return _search(_points(sets), weights, zooms, fallback)


def _particle_cov(ps: ParticleSet) -> np.ndarray:
    """Weighted covariance (2, 2) of a cloud's positions, the identity for a single particle."""
    pts = ps.positions.reshape(-1, 2)
    return np.cov(pts.T, aweights=ps.weights.ravel() + 1e-300) if pts.shape[0] > 1 else np.eye(2)


def plan_heuristic(sets: Sequence[ParticleSet], seen_last: Sequence[bool], previous: FovChoice, zooms: Sequence[ZoomLevel]) -> FovChoice:
    """Track the mean of the nearest target not seen at the last step (wide zoom level)."""
    if not sets:
        return previous
    centre = np.array([previous.rect[0] + previous.rect[2] / 2, previous.rect[1] + previous.rect[3] / 2])
    means = np.array([ps.mean() for ps in sets])
    candidates = [j for j, seen in enumerate(seen_last) if not seen] or list(range(len(sets)))
    j = min(candidates, key=lambda c: float(np.sum((means[c] - centre) ** 2)))
    level = len(zooms) - 1
    return _centred(means[j], zooms[level], level)


def plan_random(rng, zooms: Sequence[ZoomLevel]) -> FovChoice:
    """A uniformly random zoom level and FOV centre in the workspace."""
    level = int(rng.integers(len(zooms)))
    x0, x1, y0, y1 = WORKSPACE
    return _centred((rng.uniform(x0, x1), rng.uniform(y0, y1)), zooms[level], level)


def check_strategy(name: str) -> str:
    if name not in STRATEGIES:
        raise InputError("strategy", f"expected one of {STRATEGIES}, got {name!r}")
    return name
