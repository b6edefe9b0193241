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

from bisect import bisect_right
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


def _gaussian_log_density(white: np.ndarray, chol: np.ndarray) -> float:
    """``log N(v; mean, L L^T)`` of both outputs from ``white = L^{-1} (v - mean)`` and ``L``."""
    return float(-0.5 * np.sum(white**2) - 2.0 * np.sum(np.log(np.diag(chol))) - white.shape[0] * np.log(2 * np.pi))


class GibbsData:
    """The sampler's fixed data: kernel matrix of all (thinned) measurements of all items.

    Item ``j`` owns the contiguous rows ``slices[j]`` of ``kernel`` (n, n),
    ``velocities`` (n, 2) and ``noise_var`` (n,).
    """

    def __init__(self, items: Sequence[TrackData], length_scale: float):
        positions = np.vstack([item.positions for item in items])
        bounds = np.cumsum([0] + [item.positions.shape[0] for item in items])
        self.slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.rows = [np.arange(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        self.kernel = se_kernel(positions, positions, length_scale)
        self.velocities = np.vstack([item.velocities for item in items])
        self.noise_var = np.concatenate([item.noise_var for item in items])
        self._pad_items()

    def _pad_items(self) -> None:
        """Every item's rows padded to the longest item, for densities of all items in one batch.

        ``padded_rows`` (I, M) indexes the rows (0 where ``padded_mask`` is
        False); ``padded_prior`` (I, M, M) is :meth:`prior_block` padded with
        the identity and ``padded_velocities`` (I, M, 2) pads with zeros, so a
        padded Gaussian has the item's density (unit diagonal, zero residual).
        """
        sizes = np.array([r.size for r in self.rows])
        width = int(sizes.max())
        self.sizes = sizes
        self.padded_mask = np.arange(width)[None, :] < sizes[:, None]
        self.padded_rows = np.zeros((sizes.size, width), int)
        self.padded_rows[self.padded_mask] = np.concatenate(self.rows)
        self.padded_prior = np.tile(np.eye(width), (sizes.size, 1, 1))
        self.padded_velocities = np.zeros((sizes.size, width, 2))
        for j, r in enumerate(self.slices):
            m = self.rows[j].size
            self.padded_prior[j, :m, :m] = self.prior_block(j)
            self.padded_velocities[j, :m] = self.velocities[r]

    def log_posterior(self, groups: Sequence[Sequence[int]], alpha: float) -> float:
        """``log p(assignments, V | P)`` of a partition, a function of the partition alone.

        Every field's marginal is refactored from its sorted members, so a
        partition revisited with its members in another order scores the
        same to the last bit (kept samples are compared with ``>``).
        """
        total = _log_crp([len(g) for g in groups], alpha)
        for group in groups:
            idx = np.concatenate([self.rows[j] for j in sorted(group)])
            chol = np.linalg.cholesky(self.kernel[np.ix_(idx, idx)] + np.diag(self.noise_var[idx]))
            total += _gaussian_log_density(solve_triangular(chol, self.velocities[idx], lower=True,
                                                            check_finite=False), chol)
        return total

    def prior_block(self, j: int) -> np.ndarray:
        """``K(P_j, P_j) + diag(sigma_j^2)``."""
        r = self.slices[j]
        return self.kernel[r, r] + np.diag(self.noise_var[r])

    def log_prior_marginal(self, j: int) -> float:
        """``log p(V_j | P_j)`` under ``GP_0``."""
        chol = np.linalg.cholesky(self.prior_block(j))
        white = solve_triangular(chol, self.velocities[self.slices[j]], lower=True, check_finite=False)
        return _gaussian_log_density(white, chol)


class _Cluster:
    """One field's members with the Cholesky factor of their stacked data (immutable sampler state).

    ``chol`` is the lower factor ``L`` of ``K(P, P) + diag(sigma^2)`` of the
    members' rows (in joining order), ``proj = L^{-1} K(P, P_all)`` the
    whitened kernel against every item's rows and ``white_v = L^{-1} V``.
    With them a non-member's predictive (the GP conditional) is a slice and
    two small products, and a member's leave-one-out predictive is the
    inverse of its block of ``A^{-1} = L^{-T} L^{-1}``.  A joining item
    borders the factor with its predictive factor (one step of the bordered
    Cholesky algorithm); a leaving item's rows are cut out and the trailing
    block is refactored from the data (``A33 - L31 L31^T``), both in the
    numerically stable form.  Updates return new clusters, so the densities
    of all items under one state are computed once, in one batch, when first
    asked for.
    """

    def __init__(self, members: list[int], data: GibbsData, idx, chol, proj, white_v):
        self.members, self.data, self.idx = members, data, idx
        self.chol, self.proj, self.white_v = chol, proj, white_v
        self._log_predictive = None  # (I,) log p(V_j | P_j, E_k less j) of every item j

    @classmethod
    def single(cls, j: int, data: GibbsData) -> "_Cluster":
        chol = np.linalg.cholesky(data.prior_block(j))
        r = data.slices[j]
        proj = solve_triangular(chol, data.kernel[r], lower=True, check_finite=False)
        white = solve_triangular(chol, data.velocities[r], lower=True, check_finite=False)
        return cls([j], data, data.rows[j], chol, proj, white)

    def _block(self, j: int) -> tuple[int, int]:
        position = self.members.index(j)
        a = sum(self.data.rows[m].size for m in self.members[:position])
        return a, a + self.data.rows[j].size

    def predictive(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mean (m, 2), covariance (m, m) and whitened cross kernel (n, m) of non-member ``j``'s velocities."""
        data, r = self.data, self.data.slices[j]
        cross = self.proj[:, r]
        cov = data.kernel[r, r] + np.diag(data.noise_var[r]) - cross.T @ cross
        return cross.T @ self.white_v, cov, cross

    def _padded_predictives(self) -> tuple[np.ndarray, np.ndarray]:
        """Predictive means (I, M, 2) and covariances (I, M, M) of every item, padded (see ``GibbsData``).

        Non-members condition on all members, members on the others
        (leave-one-out: ``cov = (A^{-1})_jj^{-1}``, ``mean = v_j - cov (A^{-1} V)_j``).
        """
        data = self.data
        cross = self.proj[:, data.padded_rows] * data.padded_mask  # (n, I, M)
        cov = data.padded_prior - np.einsum("kia,kib->iab", cross, cross)
        mean = np.einsum("kia,kc->iac", cross, self.white_v)
        members = np.array(self.members)
        mask = data.padded_mask[members]
        local = np.zeros(mask.shape, int)
        local[mask] = np.arange(self.idx.size)  # each member's rows within the cluster (joining order)
        inverse = solve_triangular(self.chol, np.eye(self.idx.size), lower=True, check_finite=False)  # L^{-1}
        columns = inverse[:, local] * mask  # L^{-1} E_j, (n, members, M)
        precision = np.einsum("kia,kib->iab", columns, columns) + (~mask)[:, :, None] * np.eye(mask.shape[1])
        loo_cov = np.linalg.inv(precision)
        cov[members] = loo_cov
        mean[members] = data.padded_velocities[members] - loo_cov @ np.einsum("kia,kc->iac", columns, self.white_v)
        return mean, cov

    def log_predictives_all(self) -> np.ndarray:
        """``log p(V_j | P_j, E_k)`` of every item ``j`` (less ``j`` itself if a member), shape (I,)."""
        if self._log_predictive is None:
            data = self.data
            mean, cov = self._padded_predictives()
            chol = np.linalg.cholesky(cov)
            white = np.linalg.solve(chol, data.padded_velocities - mean)
            logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
            self._log_predictive = -0.5 * np.sum(white**2, axis=(1, 2)) - logdet - data.sizes * np.log(2 * np.pi)
        return self._log_predictive

    @staticmethod
    def log_predictives(clusters: Sequence["_Cluster"], j: int) -> np.ndarray:
        """``log p(V_j | P_j, E_k)`` for every cluster ``k`` (less ``j`` itself)."""
        return np.array([c.log_predictives_all()[j] for c in clusters])

    def joined(self, j: int) -> "_Cluster":
        """The cluster with item ``j`` appended."""
        mean, cov, cross = self.predictive(j)
        data, r = self.data, self.data.slices[j]
        factor = np.linalg.cholesky(cov)
        n, m = self.chol.shape[0], factor.shape[0]
        chol = np.zeros((n + m, n + m))
        chol[:n, :n], chol[n:, :n], chol[n:, n:] = self.chol, cross.T, factor
        proj = solve_triangular(factor, data.kernel[r] - cross.T @ self.proj, lower=True, check_finite=False)
        white = solve_triangular(factor, data.velocities[r] - mean, lower=True, check_finite=False)
        return _Cluster(self.members + [j], data, np.concatenate([self.idx, data.rows[j]]), chol,
                        np.vstack([self.proj, proj]), np.vstack([self.white_v, white]))

    def without(self, j: int) -> "_Cluster":
        """The cluster with member ``j`` removed (at least one member must remain)."""
        data = self.data
        a, b = self._block(j)
        tail = self.idx[b:]
        l31 = self.chol[b:, :a]
        trailing = np.linalg.cholesky(data.kernel[np.ix_(tail, tail)] + np.diag(data.noise_var[tail]) - l31 @ l31.T)
        proj = solve_triangular(trailing, data.kernel[tail] - l31 @ self.proj[:a], lower=True, check_finite=False)
        white = solve_triangular(trailing, data.velocities[tail] - l31 @ self.white_v[:a], lower=True,
                                 check_finite=False)
        keep = np.r_[0:a, b:self.idx.size]
        chol = self.chol[np.ix_(keep, keep)]
        chol[a:, a:] = trailing
        position = self.members.index(j)
        return _Cluster(self.members[:position] + self.members[position + 1:], data, self.idx[keep], chol,
                        np.vstack([self.proj[:a], proj]), np.vstack([self.white_v[:a], white]))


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
    best, best_lp = sample_assignments(GibbsData(items, s.length_scale), rng, s)
    labels = np.empty(len(items), int)
    for k, members in enumerate(best):
        labels[members] = k
    base = fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 1.0, s.length_scale)
    counts = np.array([len(m) for m in best])
    return DPGPModel(_fit_fields(tracks, best, s), counts, s.alpha, base, labels, float(best_lp))


def sample_assignments(data: GibbsData, rng, s: GibbsSettings, cluster_type=_Cluster):
    """The Gibbs chain over assignments; returns the kept partition of highest joint posterior and its log value.

    ``cluster_type`` builds and updates the per-field state (``single``,
    ``log_predictives``, ``joined``, ``without``); the tests pass a
    refactoring reference with the same interface.

    Each draw is ``rng.choice(K + 1, p=p)`` unrolled (one ``rng.random()``
    against the normalised cumulative ``p``, the same arithmetic, so the
    same stream and the same choices).  The partition carries a version
    bumped by every change: an item moved again before anything changed
    reuses its cumulative probabilities, and a kept sample equal to the
    last scored one reuses its score.  After burn-in most sweeps change
    little, so most moves cost one uniform draw.
    """
    n_items = len(data.slices)
    log_new = [data.log_prior_marginal(j) for j in range(n_items)]
    clusters: list = []
    label = np.full(n_items, -1)
    version = 0  # bumped whenever a cluster changes
    cumulative: dict[int, tuple[int, list]] = {}  # item -> (version, normalised cumulative CRP probabilities)

    def cumulative_of(j: int, candidates: list, sizes: list) -> list:
        logp = np.append(np.log(sizes) + cluster_type.log_predictives(candidates, j), np.log(s.alpha) + log_new[j])
        prob = np.exp(logp - logp.max())
        cdf = np.cumsum(prob / prob.sum())
        cdf /= cdf[-1]
        return cdf.tolist()

    def add(j: int, k: int) -> None:
        nonlocal version
        if k == len(clusters):
            clusters.append(cluster_type.single(j, data))
        else:
            clusters[k] = clusters[k].joined(j)
        label[j] = k
        version += 1

    def move(j: int) -> None:
        """One Gibbs update of item ``j``: the CRP over the other items' fields; leaves unchanged if it stays."""
        nonlocal version
        old = label[j]
        alone = len(clusters[old].members) == 1
        cached = cumulative.get(j)
        if cached is not None and cached[0] == version:
            cdf = cached[1]
        else:
            candidates = [c for k, c in enumerate(clusters) if not (alone and k == old)]
            sizes = [len(c.members) - (c is clusters[old]) for c in candidates]
            cdf = cumulative_of(j, candidates, sizes)
            cumulative[j] = (version, cdf)
        k = bisect_right(cdf, rng.random())
        if k == old and not alone:
            return
        if alone:
            single = clusters.pop(old)
            label[label > old] -= 1
            if k == len(clusters):  # a new field of its own again: the same state, now listed last
                clusters.append(single)
                label[j] = k
                version += 1
                return
        else:
            clusters[old] = clusters[old].without(j)
        add(j, k)

    for j in rng.permutation(n_items):  # sequential CRP initialisation
        j = int(j)
        add(j, bisect_right(cumulative_of(j, clusters, [len(c.members) for c in clusters]), rng.random()))
    best, best_lp, scored = None, -np.inf, -1
    total = s.burn_in + s.samples * s.thinning
    for sweep in range(1, total + 1):
        for j in rng.permutation(n_items).tolist():
            move(j)
        if sweep > s.burn_in and (sweep - s.burn_in) % s.thinning == 0 and version != scored:
            scored = version
            lp = data.log_posterior([c.members for c in clusters], s.alpha)
            if lp > best_lp:
                best, best_lp = [list(c.members) for c in clusters], lp
    return best, best_lp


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
