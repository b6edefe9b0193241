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
mixtures of GPs.  Its chain is compiled with numba (cached on disk beside this
module; the first use on a fresh checkout compiles it, ~25 CPU-s).  For speed
each trajectory enters the likelihoods through at most ``max_points`` evenly
spaced measurements (the fields are fitted to every measurement afterwards).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import lgamma
from typing import Sequence

import numpy as np
from numba import njit, types
from numba.typed import List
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


# The collapsed Gibbs chain, compiled with numba (cached on disk).  Each field's state is the lower
# Cholesky factor ``L`` of ``K(P, P) + diag(sigma^2)`` of its members' rows (in joining order),
# ``proj = L^{-1} K(P, P_all)`` (the whitened kernel against every item's rows), ``white = L^{-1} V``
# and the log predictive density of every item under it.  A joining item borders the factor with
# its predictive factor (one step of the bordered Cholesky algorithm); a leaving item's rows are cut
# out and the trailing block is refactored from the data (``A33 - L31 L31^T``).  The linear algebra
# of these small blocks (at most ``max_points`` rows per item) is written as loops: no library
# offers it without a Python call per block.


_INDEX_ARRAY, _VECTOR, _MATRIX = types.int64[::1], types.float64[::1], types.float64[:, ::1]


@njit(cache=True)
def _forward(chol, rhs):
    """``L^{-1} rhs`` by forward substitution; ``chol`` lower triangular (n, n), ``rhs`` (n, p)."""
    n, p = rhs.shape
    x = np.empty((n, p))
    for i in range(n):
        for c in range(p):
            x[i, c] = rhs[i, c]
        for k in range(i):
            f = chol[i, k]
            for c in range(p):
                x[i, c] -= f * x[k, c]
        d = chol[i, i]
        for c in range(p):
            x[i, c] /= d
    return x


@njit(cache=True)
def _lower_inverse(chol):
    """``L^{-1}`` (lower triangular) of a lower Cholesky factor (n, n)."""
    n = chol.shape[0]
    x = np.zeros((n, n))
    for i in range(n):
        x[i, i] = 1.0 / chol[i, i]
        for c in range(i):
            s = 0.0
            for k in range(c, i):
                s -= chol[i, k] * x[k, c]
            x[i, c] = s / chol[i, i]
    return x


@njit(cache=True)
def _cholesky(a):
    """Lower Cholesky factor of a symmetric positive definite matrix (n, n)."""
    n = a.shape[0]
    chol = np.zeros((n, n))
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= chol[j, k] * chol[j, k]
        if not s > 0.0:
            raise np.linalg.LinAlgError("Matrix is not positive definite.")
        d = np.sqrt(s)
        chol[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= chol[i, k] * chol[j, k]
            chol[i, j] = t / d
    return chol


@njit(cache=True)
def _log_density(residual, chol):
    """``log N(residual; 0, L L^T)`` of both outputs, ``residual`` (m, 2), ``chol`` the factor (m, m)."""
    white = _forward(chol, residual)
    m = residual.shape[0]
    quad, logdiag = 0.0, 0.0
    for i in range(m):
        quad += white[i, 0] ** 2 + white[i, 1] ** 2
        logdiag += np.log(chol[i, i])
    return -0.5 * quad - 2.0 * logdiag - m * np.log(2.0 * np.pi)


@njit(cache=True)
def _prior_block(kernel, noise_var, rows):
    """``K(P_r, P_r) + diag(sigma_r^2)`` of the global rows ``rows``."""
    m = rows.size
    block = np.empty((m, m))
    for p in range(m):
        for q in range(m):
            block[p, q] = kernel[rows[p], rows[q]]
        block[p, p] += noise_var[rows[p]]
    return block


@njit(cache=True)
def _log_predictive_row(members, chol, proj, white, kernel, velocities, noise_var, starts):
    """``log p(V_j | P_j, E_k)`` of every item ``j`` under one field state, shape (I,).

    Non-members condition on all members (the GP conditional from ``proj``); members on the
    others (leave-one-out from their block ``B`` of ``A^{-1} = L^{-T} L^{-1}``: the residual is
    ``B^{-1} (A^{-1} V)_j``, so the density is ``N(B^{-1} g; 0, B^{-1})`` with ``g = (A^{-1} V)_j``).
    """
    n_items = starts.size - 1
    n = chol.shape[0]
    out = np.empty(n_items)
    is_member = np.zeros(n_items, np.bool_)
    for j in members:
        is_member[j] = True
    for j in range(n_items):
        if is_member[j]:
            continue
        a, m = starts[j], starts[j + 1] - starts[j]
        cov = np.empty((m, m))
        residual = np.empty((m, 2))
        for p in range(m):
            for q in range(m):
                s = kernel[a + p, a + q]
                for k in range(n):
                    s -= proj[k, a + p] * proj[k, a + q]
                cov[p, q] = s
            cov[p, p] += noise_var[a + p]
            for c in range(2):
                s = velocities[a + p, c]
                for k in range(n):
                    s -= proj[k, a + p] * white[k, c]
                residual[p, c] = s
        out[j] = _log_density(residual, _cholesky(cov))
    inverse = _lower_inverse(chol)
    offset = 0
    for j in members:
        m = starts[j + 1] - starts[j]
        block = np.empty((m, m))
        g = np.empty((m, 2))
        for p in range(m):
            for q in range(m):
                s = 0.0
                for k in range(offset + max(p, q), n):
                    s += inverse[k, offset + p] * inverse[k, offset + q]
                block[p, q] = s
            for c in range(2):
                s = 0.0
                for k in range(offset + p, n):
                    s += inverse[k, offset + p] * white[k, c]
                g[p, c] = s
        factor = _cholesky(block)
        w = _forward(factor, g)
        quad, logdiag = 0.0, 0.0
        for i in range(m):
            quad += w[i, 0] ** 2 + w[i, 1] ** 2
            logdiag += np.log(factor[i, i])
        out[j] = -0.5 * quad + 2.0 * logdiag - m * np.log(2.0 * np.pi)
        offset += m
    return out


@njit(cache=True)
def _single(j, kernel, velocities, noise_var, starts):
    """The state (rows, factor, proj, white) of a field holding item ``j`` alone."""
    rows = np.arange(starts[j], starts[j + 1])
    chol = _cholesky(_prior_block(kernel, noise_var, rows))
    return rows, chol, _forward(chol, kernel[rows]), _forward(chol, velocities[rows])


@njit(cache=True)
def _residual_rows(target, rows, left, right):
    """``target[rows] - left^T right`` with ``left`` (n, m) and ``right`` (n, p); ``target`` indexed by row."""
    n, m = left.shape
    p = right.shape[1]
    out = np.empty((m, p))
    for i in range(m):
        for c in range(p):
            out[i, c] = target[rows[i], c]
        for k in range(n):
            f = left[k, i]
            for c in range(p):
                out[i, c] -= f * right[k, c]
    return out


@njit(cache=True)
def _joined(rows, chol, proj, white, j, kernel, velocities, noise_var, starts):
    """The state with item ``j`` appended: the factor bordered by ``j``'s predictive factor."""
    n = chol.shape[0]
    new = np.arange(starts[j], starts[j + 1])
    m = new.size
    cross = np.empty((n, m))
    for k in range(n):
        for i in range(m):
            cross[k, i] = proj[k, new[i]]
    cov = _prior_block(kernel, noise_var, new)
    for p in range(m):
        for q in range(m):
            for k in range(n):
                cov[p, q] -= cross[k, p] * cross[k, q]
    factor = _cholesky(cov)
    bordered = np.zeros((n + m, n + m))
    bordered[:n, :n] = chol
    bordered[n:, :n] = cross.T
    bordered[n:, n:] = factor
    size = proj.shape[1]
    grown_proj = np.empty((n + m, size))
    grown_proj[:n] = proj
    grown_proj[n:] = _forward(factor, _residual_rows(kernel, new, cross, proj))
    grown_white = np.empty((n + m, 2))
    grown_white[:n] = white
    grown_white[n:] = _forward(factor, _residual_rows(velocities, new, cross, white))
    return np.concatenate((rows, new)), bordered, grown_proj, grown_white


@njit(cache=True)
def _without(rows, chol, proj, white, a, b, kernel, velocities, noise_var):
    """The state with the member owning cluster rows ``a .. b-1`` removed (the trailing block refactored)."""
    n = chol.shape[0]
    tail = rows[b:]
    t = tail.size
    l13 = np.ascontiguousarray(chol[b:, :a].T)  # (a, t)
    block = _prior_block(kernel, noise_var, tail)
    for p in range(t):
        for q in range(t):
            for k in range(a):
                block[p, q] -= l13[k, p] * l13[k, q]
    trailing = _cholesky(block)
    size = n - (b - a)
    cut = np.zeros((size, size))
    cut[:a, :a] = chol[:a, :a]
    cut[a:, :a] = l13.T
    cut[a:, a:] = trailing
    cut_proj = np.empty((size, proj.shape[1]))
    cut_proj[:a] = proj[:a]
    cut_proj[a:] = _forward(trailing, _residual_rows(kernel, tail, l13, proj[:a]))
    cut_white = np.empty((size, 2))
    cut_white[:a] = white[:a]
    cut_white[a:] = _forward(trailing, _residual_rows(velocities, tail, l13, white[:a]))
    return np.concatenate((rows[:a], tail)), cut, cut_proj, cut_white


@njit(cache=True)
def _block_start(members, j, starts):
    """The first row of member ``j``'s block within its field's rows (members in joining order)."""
    a = starts[j] - starts[j]
    for q in members:
        if q == j:
            break
        a += starts[q + 1] - starts[q]
    return a


@njit(cache=True)
def _draw(cdf_weights, u):
    """``bisect_right`` of the normalised cumulative of ``exp(logp - max)`` at the uniform ``u``."""
    top = cdf_weights.max()
    prob = np.exp(cdf_weights - top)
    prob = prob / prob.sum()
    cdf = np.cumsum(prob)
    cdf /= cdf[-1]
    k = 0
    while k < cdf.size and cdf[k] <= u:
        k += 1
    return k


@njit(cache=True)
def _add(j, k, label, members, rows, chols, projs, whites, logps, kernel, velocities, noise_var, starts):
    """Item ``j`` joins field ``k`` (a new field if ``k`` is the number of fields)."""
    if k == len(members):
        r, c, p, w = _single(j, kernel, velocities, noise_var, starts)
        members.append(np.array([j]))
        rows.append(r)
        chols.append(c)
        projs.append(p)
        whites.append(w)
    else:
        r, c, p, w = _joined(rows[k], chols[k], projs[k], whites[k], j, kernel, velocities, noise_var, starts)
        members[k] = np.append(members[k], j)
        rows[k], chols[k], projs[k], whites[k] = r, c, p, w
    lp = _log_predictive_row(members[k], c, p, w, kernel, velocities, noise_var, starts)
    if k == len(logps):
        logps.append(lp)
    else:
        logps[k] = lp
    label[j] = k


@njit(cache=True)
def _chain(kernel, velocities, noise_var, starts, log_new, log_alpha, permutations, uniforms, burn_in, thinning,
           samples):
    """The Gibbs chain on pre-drawn permutations and uniforms; returns the kept partitions.

    Returns ``fresh`` (samples,): whether the partition changed since the last kept one, and per
    kept sample the members flattened in field order (samples, I) with the field sizes (samples, I).
    """
    n_items = starts.size - 1
    members, rows = List.empty_list(_INDEX_ARRAY), List.empty_list(_INDEX_ARRAY)  # per field, in field order
    chols, projs = List.empty_list(_MATRIX), List.empty_list(_MATRIX)
    whites, logps = List.empty_list(_MATRIX), List.empty_list(_VECTOR)
    label = np.full(n_items, -1, np.int64)
    version, scored = 0, -1
    fresh = np.zeros(samples, np.bool_)
    kept = np.zeros((samples, n_items), np.int64)
    kept_sizes = np.zeros((samples, n_items), np.int64)

    for t in range(n_items):  # sequential CRP initialisation
        j = permutations[0, t]
        logp = np.empty(len(members) + 1)
        for k in range(len(members)):
            logp[k] = np.log(members[k].size) + logps[k][j]
        logp[-1] = log_alpha + log_new[j]
        _add(j, _draw(logp, uniforms[0, t]), label, members, rows, chols, projs, whites, logps, kernel, velocities,
             noise_var, starts)
        version += 1
    for sweep in range(1, burn_in + samples * thinning + 1):
        for t in range(n_items):
            j = permutations[sweep, t]
            old = label[j]
            alone = members[old].size == 1
            logp = np.empty(len(members) + (0 if alone else 1))
            i = 0
            for k in range(len(members)):
                if alone and k == old:
                    continue
                logp[i] = np.log(members[k].size - (1 if k == old else 0)) + logps[k][j]
                i += 1
            logp[-1] = log_alpha + log_new[j]
            k = _draw(logp, uniforms[sweep, t])
            if k == old and not alone:
                continue
            version += 1
            if alone:
                m, r, c, p, w, lp = (members.pop(old), rows.pop(old), chols.pop(old), projs.pop(old),
                                     whites.pop(old), logps.pop(old))
                for i in range(n_items):
                    if label[i] > old:
                        label[i] -= 1
                if k == len(members):  # a new field of its own again: the same state, now listed last
                    members.append(m)
                    rows.append(r)
                    chols.append(c)
                    projs.append(p)
                    whites.append(w)
                    logps.append(lp)
                    label[j] = k
                    continue
            else:
                a = _block_start(members[old], j, starts)
                b = a + starts[j + 1] - starts[j]
                r, c, p, w = _without(rows[old], chols[old], projs[old], whites[old], a, b, kernel, velocities,
                                      noise_var)
                members[old] = members[old][members[old] != j]
                rows[old], chols[old], projs[old], whites[old] = r, c, p, w
                logps[old] = _log_predictive_row(members[old], c, p, w, kernel, velocities, noise_var, starts)
            _add(j, k, label, members, rows, chols, projs, whites, logps, kernel, velocities, noise_var, starts)
        if sweep > burn_in and (sweep - burn_in) % thinning == 0:
            s = (sweep - burn_in) // thinning - 1
            fresh[s] = version != scored
            scored = version
            i = 0
            for k in range(len(members)):
                kept_sizes[s, k] = members[k].size
                for q in members[k]:
                    kept[s, i] = q
                    i += 1
    return fresh, kept, kept_sizes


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


def sample_assignments(data: GibbsData, rng, s: GibbsSettings):
    """The Gibbs chain over assignments; returns the kept partition of highest joint posterior and its log value.

    Item ``j`` joins field ``k`` with probability proportional to ``n_k p(V_j | P_j, E_k less j)``
    and a new field with ``alpha p(V_j | P_j)``; each sweep visits the items in a random order.
    Every draw of the chain is made up front, in the order the chain uses them (per sweep, and for
    the sequential initialisation, one permutation of the items, then one uniform per item against
    the normalised cumulative probabilities), so the compiled chain consumes ``rng`` exactly as
    ``rng.permutation`` and ``rng.choice`` would one move at a time.  The kept samples (after
    burn-in, every ``thinning`` sweeps) are scored by :meth:`GibbsData.log_posterior`.
    """
    n_items = len(data.slices)
    log_new = np.array([data.log_prior_marginal(j) for j in range(n_items)])
    sweeps = s.burn_in + s.samples * s.thinning
    permutations = np.empty((sweeps + 1, n_items), np.int64)
    uniforms = np.empty((sweeps + 1, n_items))
    for sweep in range(sweeps + 1):
        permutations[sweep] = rng.permutation(n_items)
        uniforms[sweep] = rng.random(n_items)
    starts = np.array([0] + [sl.stop for sl in data.slices], np.int64)
    fresh, kept, sizes = _chain(data.kernel, data.velocities, data.noise_var, starts, log_new, float(np.log(s.alpha)),
                                permutations, uniforms, s.burn_in, s.thinning, s.samples)
    best, best_lp = None, -np.inf
    for sample in np.flatnonzero(fresh):
        bounds = np.cumsum(sizes[sample][sizes[sample] > 0])
        groups = [part.tolist() for part in np.split(kept[sample][:bounds[-1]], bounds[:-1])]
        lp = data.log_posterior(groups, s.alpha)
        if lp > best_lp:
            best, best_lp = groups, lp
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
