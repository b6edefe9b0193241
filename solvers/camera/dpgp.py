"""DP-GP mixture of velocity fields (3.20) learned by collapsed Gibbs sampling,
and the association probabilities w_ij (3.34)-(3.35).

Each observed trajectory (its position/velocity measurements (2.5)) belongs to
one velocity field; the field indices follow a Chinese-restaurant process with
strength ``alpha`` and each field is a GP (``models/gp.py``) with base measure
``GP_0 = GP(0, c)``.  The sampler integrates the fields out: trajectory ``j``
joins existing field ``k`` with probability proportional to
``n_k p(V_j | P_j, E_k)`` and a new field with ``alpha p(V_j | P_j)`` -- exact
GP conditional marginal likelihoods of all of ``j``'s velocities (both outputs).

The Gibbs sampler is written by hand: no maintained library samples DP
mixtures of GPs.  For speed each trajectory enters the likelihoods through at
most ``max_points`` evenly spaced measurements (the fields are fitted to every
measurement afterwards).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import lgamma
from typing import Sequence

import numpy as np
from scipy.linalg import solve_triangular

from sensorplan.models.errors import InputError
from sensorplan.models.gp import GaussianProcess, fit_gp, se_kernel

__all__ = ["TrackData", "DPGPModel", "GibbsSettings", "fit_dpgp", "association_probabilities", "prior_model"]


@dataclass(frozen=True)
class TrackData:
    """Measurements of one target: positions ``y`` (m, 2), velocities ``z`` (m, 2), noise variances (m,)."""

    positions: np.ndarray
    velocities: np.ndarray
    noise_var: np.ndarray

    def thinned(self, max_points: int) -> "TrackData":
        m = self.positions.shape[0]
        if m <= max_points:
            return self
        keep = np.unique(np.linspace(0, m - 1, max_points).round().astype(int))
        return TrackData(self.positions[keep], self.velocities[keep], self.noise_var[keep])


@dataclass(frozen=True)
class GibbsSettings:
    """MCMC settings (defaults of Sec. 5.2: burn-in 200, 40 samples, thinning 5)."""

    burn_in: int = 200
    samples: int = 40
    thinning: int = 5
    alpha: float = 1.0
    length_scale: float = 4.0
    max_points: int = 8
    max_field_points: int = 300


@dataclass(frozen=True)
class DPGPModel:
    """A DP-GP sample: fields, their trajectory counts, the DP strength.

    ``fields[k]`` is the GP posterior of field ``k``; ``base`` is ``GP_0`` (a
    new, unseen field).  ``assignments`` labels the training trajectories.
    """

    fields: tuple[GaussianProcess, ...]
    counts: np.ndarray
    alpha: float
    base: GaussianProcess
    assignments: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    log_posterior: float = 0.0

    def field_prior(self) -> np.ndarray:
        """``p(G_j = i | E(k))``: CRP probabilities of the fields and of a new one (last), shape (K+1,)."""
        c = np.append(self.counts.astype(float), self.alpha)
        return c / c.sum()

    def fields_with_base(self) -> list[GaussianProcess]:
        return list(self.fields) + [self.base]


def _logpdf_two_outputs(v: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> float:
    chol = np.linalg.cholesky(cov)
    r = solve_triangular(chol, v - mean, lower=True, check_finite=False)
    m = v.shape[0]
    return float(-0.5 * np.sum(r**2) - 2.0 * np.sum(np.log(np.diag(chol))) - m * np.log(2 * np.pi))


class _Cluster:
    """Cached Cholesky factor of one field's stacked data (mutable sampler state).

    ``kernel`` is the kernel matrix of all (thinned) measurements of all
    items, computed once per fit; ``rows[j]`` indexes item ``j``'s rows.
    """

    def __init__(self, members: list[int], data):
        kernel, rows, v_all, s2_all = data
        self.members = members
        idx = np.concatenate([rows[j] for j in members])
        self.idx, self.data = idx, data
        self.chol = np.linalg.cholesky(kernel[np.ix_(idx, idx)] + np.diag(s2_all[idx]))
        self.white_v = solve_triangular(self.chol, v_all[idx], lower=True, check_finite=False)
        self.log_marginal = float(
            -0.5 * np.sum(self.white_v**2) - 2.0 * np.sum(np.log(np.diag(self.chol))) - idx.size * np.log(2 * np.pi)
        )

    def log_predictive(self, j: int) -> float:
        kernel, rows, v_all, s2_all = self.data
        r = rows[j]
        w = solve_triangular(self.chol, kernel[np.ix_(self.idx, r)], lower=True, check_finite=False)
        cov = kernel[np.ix_(r, r)] - w.T @ w + np.diag(s2_all[r])
        return _logpdf_two_outputs(v_all[r], w.T @ self.white_v, cov)


def _log_prior_marginal(j: int, data) -> float:
    kernel, rows, v_all, s2_all = data
    r = rows[j]
    return _logpdf_two_outputs(v_all[r], np.zeros_like(v_all[r]), kernel[np.ix_(r, r)] + np.diag(s2_all[r]))


def _log_crp(sizes: Sequence[int], alpha: float) -> float:
    n = sum(sizes)
    return len(sizes) * np.log(alpha) + sum(lgamma(s) for s in sizes) + lgamma(alpha) - lgamma(alpha + n)


def _fit_fields(tracks: Sequence[TrackData], groups: list[list[int]], s: GibbsSettings):
    fields = []
    for members in groups:
        p = np.vstack([tracks[j].positions for j in members])
        v = np.vstack([tracks[j].velocities for j in members])
        s2 = np.concatenate([tracks[j].noise_var for j in members])
        if p.shape[0] > s.max_field_points:
            keep = np.unique(np.linspace(0, p.shape[0] - 1, s.max_field_points).round().astype(int))
            p, v, s2 = p[keep], v[keep], s2[keep]
        fields.append(fit_gp(p, v, s2, s.length_scale))
    return tuple(fields)


def prior_model(settings: GibbsSettings = GibbsSettings()) -> DPGPModel:
    """The DP-GP before any data: no fields, only ``GP_0``."""
    base = fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 1.0, settings.length_scale)
    return DPGPModel((), np.zeros(0, int), settings.alpha, base, np.zeros(0, int), 0.0)


def fit_dpgp(tracks: Sequence[TrackData], rng, settings: GibbsSettings = GibbsSettings()) -> DPGPModel:
    """Collapsed Gibbs sampling of the trajectory-to-field assignments (3.20).

    Parameters
    ----------
    tracks : sequence of TrackData
        One entry per observed trajectory (at least one measurement each).
    rng : numpy.random.Generator
    settings : GibbsSettings
        Burn-in sweeps, kept samples, thinning, ``alpha``, kernel length scale.

    Returns
    -------
    DPGPModel
        The kept sample (after burn-in, every ``thinning`` sweeps) of highest
        joint posterior ``p(assignments, V | P)``, with its fields fitted.
    """
    s = settings
    if s.burn_in < 0 or s.samples < 1 or s.thinning < 1:
        raise InputError("settings", "need burn_in >= 0, samples >= 1, thinning >= 1")
    tracks = [t for t in tracks if t.positions.shape[0] > 0]
    if not tracks:
        return prior_model(s)
    items = [t.thinned(s.max_points) for t in tracks]
    ell = s.length_scale
    p_all = np.vstack([item.positions for item in items])
    sizes = np.cumsum([0] + [item.positions.shape[0] for item in items])
    rows = [np.arange(a, b) for a, b in zip(sizes[:-1], sizes[1:])]
    data = (se_kernel(p_all, p_all, ell), rows, np.vstack([item.velocities for item in items]),
            np.concatenate([item.noise_var for item in items]))
    log_new = [_log_prior_marginal(j, data) for j in range(len(items))]

    clusters: list[_Cluster] = []
    label = np.full(len(items), -1)

    def assign(j: int) -> None:
        logp = [np.log(len(c.members)) + c.log_predictive(j) for c in clusters]
        logp.append(np.log(s.alpha) + log_new[j])
        logp = np.array(logp)
        prob = np.exp(logp - logp.max())
        k = int(rng.choice(len(prob), p=prob / prob.sum()))
        if k == len(clusters):
            clusters.append(_Cluster([j], data))
        else:
            clusters[k] = _Cluster(clusters[k].members + [j], data)
        label[j] = k

    def remove(j: int) -> None:
        k = label[j]
        members = [m for m in clusters[k].members if m != j]
        if members:
            clusters[k] = _Cluster(members, data)
        else:
            clusters.pop(k)
            label[label > k] -= 1
        label[j] = -1

    for j in rng.permutation(len(items)):  # sequential CRP initialisation
        assign(int(j))
    best, best_lp = None, -np.inf
    total = s.burn_in + s.samples * s.thinning
    for sweep in range(1, total + 1):
        for j in rng.permutation(len(items)):
            remove(int(j))
            assign(int(j))
        if sweep > s.burn_in and (sweep - s.burn_in) % s.thinning == 0:
            lp = _log_crp([len(c.members) for c in clusters], s.alpha) + sum(c.log_marginal for c in clusters)
            if lp > best_lp:
                best, best_lp = [list(c.members) for c in clusters], lp
    labels = np.empty(len(items), int)
    for k, members in enumerate(best):
        labels[members] = k
    base = fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 1.0, ell)
    counts = np.array([len(m) for m in best])
    return DPGPModel(_fit_fields(tracks, best, s), counts, s.alpha, base, labels, float(best_lp))


def association_probabilities(model: DPGPModel, track: TrackData | None) -> np.ndarray:
    """``w_ij`` (3.34): posterior probability of each field (and of a new one, last).

    The likelihood is the product (3.35) of the per-measurement predictive
    densities ``N(z; mu(y), (var(y) + sigma_v^2) I)``; with no measurements
    (``track`` None or empty) it is the prior ``p(G_j = i | E(k))``.
    """
    prior = model.field_prior()
    if track is None or track.positions.shape[0] == 0:
        return prior
    loglik = np.array([gp.predictive_logpdf(track.positions, track.velocities, track.noise_var)
                       for gp in model.fields_with_base()])
    logp = np.log(prior) + loglik
    p = np.exp(logp - logp.max())
    return p / p.sum()
