"""SIR particle filter of one target under a DP-GP model (4.44)-(4.52), and the
Monte Carlo DP-GP expected KL (4.60)-(4.61).

Target ``j`` carries ``S`` particles per velocity field ``i``; the weights of
field ``i`` sum to the association probability ``w_ji`` (4.46), all weights to 1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.expected_kl import KLPrecomputation, expected_kl, expected_kl_levels
from sensorplan.models.gp import GaussianProcess

__all__ = [
    "ParticleSet",
    "initial_particles",
    "predict",
    "transition",
    "sample_transient",
    "update_not_seen",
    "update_seen",
    "in_rectangle",
    "particle_information",
    "particle_information_levels",
    "mc_expected_kl",
]


@dataclass(frozen=True)
class ParticleSet:
    """Weighted particles ``P_ji`` (4.45) of one target.

    Attributes
    ----------
    positions : ndarray, shape (N, S, 2)
        ``chi_jis`` [m] for N velocity fields and S particles per field.
    weights : ndarray, shape (N, S)
        ``omega_jis``, summing over s to ``w_ji`` (4.46) and over all to 1.
    """

    positions: np.ndarray
    weights: np.ndarray

    @property
    def field_probabilities(self) -> np.ndarray:
        """``w_ji`` (4.46), shape (N,)."""
        return self.weights.sum(axis=1)

    def mean(self) -> np.ndarray:
        """Posterior mean position [m], shape (2,)."""
        return np.einsum("is,isk->k", self.weights, self.positions)


def initial_particles(position, position_var: float, field_probabilities, particles: int, rng) -> ParticleSet:
    """Particles around a first position measurement ``y`` with covariance ``sigma_x^2 I``."""
    w = np.asarray(field_probabilities, dtype=float)
    if particles < 1:
        raise InputError("particles", "need at least one particle")
    pos = np.asarray(position, float) + np.sqrt(position_var) * rng.standard_normal((w.size, particles, 2))
    return ParticleSet(pos, np.repeat(w[:, None] / particles, particles, axis=1))


def transition(ps: ParticleSet, fields: Sequence[GaussianProcess], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Means ``eta`` (4.47) and standard deviations ``sqrt(Sigma) dt`` (4.48) of the mixture components.

    Returns arrays of shape (N, S, 2) and (N, S); ``mu``, ``Sigma = var I`` are
    the GP posterior (3.30)-(3.31) at each particle (4.44).
    """
    n_fields = ps.positions.shape[0]
    if len(fields) != n_fields:
        raise InputError("fields", f"expected {n_fields} velocity fields, got {len(fields)}")
    eta = np.empty_like(ps.positions)
    sd = np.empty(ps.weights.shape)
    for i, gp in enumerate(fields):
        mean, var = gp.predict(ps.positions[i])
        eta[i] = ps.positions[i] + mean * dt
        sd[i] = np.sqrt(var) * dt
    return eta, sd


def sample_transient(ps: ParticleSet, eta: np.ndarray, sd: np.ndarray, rng, particles: int | None = None) -> ParticleSet:
    """Draw the transient particles (4.49) from the mixture; weights ``w_ji / S`` (4.51)."""
    n_fields, s_old, _ = ps.positions.shape
    s_new = s_old if particles is None else int(particles)
    w_field = ps.field_probabilities
    out = np.empty((n_fields, s_new, 2))
    for i in range(n_fields):
        probs = ps.weights[i] / w_field[i] if w_field[i] > 0 else np.full(s_old, 1.0 / s_old)
        k = rng.choice(s_old, size=s_new, p=probs)  # (4.49)
        out[i] = eta[i, k] + sd[i, k, None] * rng.standard_normal((s_new, 2))
    return ParticleSet(out, np.repeat(w_field[:, None] / s_new, s_new, axis=1))  # (4.51)


def predict(ps: ParticleSet, fields: Sequence[GaussianProcess], dt: float, rng, particles: int | None = None) -> ParticleSet:
    """Transient particles ``P_ji(k+1^-)`` (4.47)-(4.51).

    Each field's particles are drawn i.i.d. from the Gaussian mixture
    ``sum_s omega_jis / w_ji N(chi + mu dt, Sigma dt^2)`` (4.47)-(4.49), where
    ``mu``, ``Sigma`` are the GP posterior (3.30)-(3.31) at ``chi`` (4.44);
    the new weights are ``w_ji / S`` (4.51).

    Parameters
    ----------
    fields : sequence of GaussianProcess, length N
    dt : float
        Time step ``delta t`` [s].
    particles : int, optional
        ``S`` of the new set (default: unchanged).
    """
    eta, sd = transition(ps, fields, dt)
    return sample_transient(ps, eta, sd, rng, particles)


def in_rectangle(positions, rect) -> np.ndarray:
    """Closed-rectangle membership; ``rect = (x, y, lx, ly)`` (lower-left corner, size)."""
    x, y, lx, ly = rect
    p = np.asarray(positions)
    return (p[..., 0] >= x) & (p[..., 0] <= x + lx) & (p[..., 1] >= y) & (p[..., 1] <= y + ly)


def _normalised(ps: ParticleSet, weights: np.ndarray) -> ParticleSet:
    total = weights.sum()
    if total <= 0:  # the evidence contradicts every particle: keep the prediction
        return ps
    return ParticleSet(ps.positions, weights / total)


def update_not_seen(ps: ParticleSet, rect) -> ParticleSet:
    """Empty measurement ``m_j(k+1)``: zero the particles inside the FOV, renormalise (Sec. 4.5.1)."""
    return _normalised(ps, np.where(in_rectangle(ps.positions, rect), 0.0, ps.weights))


def update_seen(ps: ParticleSet, y, position_var: float, field_probabilities=None) -> ParticleSet:
    """Measurement update (4.52), corrected: the position ``y`` and ``Sigma_x`` (see docs/deviations.md, (4.52)).

    ``omega_jis ∝ omega_jis(k+1^-) N(y; chi_jis, sigma_x^2 I)`` within each
    field, scaled so field ``i`` sums to ``w_ji``: the given association
    probabilities (3.34), or the current ones.
    """
    w_field = ps.field_probabilities if field_probabilities is None else np.asarray(field_probabilities, float)
    d2 = np.sum((ps.positions - np.asarray(y, float)) ** 2, axis=2)
    loglik = -0.5 * d2 / position_var
    lik = np.exp(loglik - loglik.max(axis=1, keepdims=True)) * ps.weights
    sums = lik.sum(axis=1, keepdims=True)
    safe = np.where(sums > 0, sums, 1.0)
    weights = np.where(sums > 0, lik / safe, 1.0 / lik.shape[1]) * w_field[:, None]
    return _normalised(ps, weights)


def particle_information(ps: ParticleSet, pres: Sequence[KLPrecomputation], noise_var: float, position_var: float = 0.0) -> np.ndarray:
    """Weights (4.86) ``omega_jis h_i[chi_jis]`` of every particle, shape (N, S)."""
    h = np.stack([expected_kl(pre, ps.positions[i], noise_var, position_var) for i, pre in enumerate(pres)])
    return ps.weights * h


def particle_information_levels(ps: ParticleSet, pres: Sequence[KLPrecomputation], noise_vars) -> np.ndarray:
    """:func:`particle_information` (``Sigma_x = 0``) at every zoom level's ``sigma_v^2``, shape (Z, N, S).

    Slice ``l`` equals ``particle_information(ps, pres, noise_vars[l])`` bit for bit.
    """
    h = np.stack([expected_kl_levels(pre, ps.positions[i], noise_vars) for i, pre in enumerate(pres)], axis=1)
    return ps.weights * h


def mc_expected_kl(sets: Sequence[ParticleSet], pres: Sequence[KLPrecomputation], rect, noise_var: float, position_var: float = 0.0) -> float:
    """Monte Carlo DP-GP expected KL (4.60)-(4.61) of the FOV ``rect`` over all targets.

    ``sum_j sum_i sum_{chi in S(k+1)} omega_jis h_i[chi_jis]``, with the
    transient particles of :func:`predict` (``omega = w_ji / S``).
    """
    total = 0.0
    for ps in sets:
        info = particle_information(ps, pres, noise_var, position_var)
        total += float(np.sum(info[in_rectangle(ps.positions, rect)]))
    return total
