"""The block-updated DP-GP Gibbs chain of the previous implementation (pure Python and numpy).

Each field's state keeps the Cholesky factor of its members' data and the
whitened kernel against every item, bordered when an item joins and cut when
one leaves; the predictive densities of all items under a new state are
computed in one padded numpy batch.  The compiled chain of
:mod:`sensorplan.solvers.camera.dpgp` performs the same updates with the
same random draws; this copy is kept to check it (the same partitions and
log posterior) and to time it against.
"""
from bisect import bisect_right
from typing import Sequence

import numpy as np
from scipy.linalg import solve_triangular


def pad_items(data) -> None:
    """Attach every item's rows padded to the longest item (``padded_*`` attributes) to ``data``."""
    if hasattr(data, "padded_rows"):
        return
    sizes = np.array([r.size for r in data.rows])
    width = int(sizes.max())
    data.sizes = sizes
    data.padded_mask = np.arange(width)[None, :] < sizes[:, None]
    data.padded_rows = np.zeros((sizes.size, width), int)
    data.padded_rows[data.padded_mask] = np.concatenate(data.rows)
    data.padded_prior = np.tile(np.eye(width), (sizes.size, 1, 1))
    data.padded_velocities = np.zeros((sizes.size, width, 2))
    for j, r in enumerate(data.slices):
        m = data.rows[j].size
        data.padded_prior[j, :m, :m] = data.prior_block(j)
        data.padded_velocities[j, :m] = data.velocities[r]


class BlockCluster:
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

    def __init__(self, members, data, idx, chol, proj, white_v):
        self.members, self.data, self.idx = members, data, idx
        self.chol, self.proj, self.white_v = chol, proj, white_v
        self._log_predictive = None  # (I,) log p(V_j | P_j, E_k less j) of every item j

    @classmethod
    def single(cls, j: int, data) -> "BlockCluster":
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
        """Predictive means (I, M, 2) and covariances (I, M, M) of every item, padded (see ``pad_items``).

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
    def log_predictives(clusters: Sequence["BlockCluster"], j: int) -> np.ndarray:
        """``log p(V_j | P_j, E_k)`` for every cluster ``k`` (less ``j`` itself)."""
        return np.array([c.log_predictives_all()[j] for c in clusters])

    def joined(self, j: int) -> "BlockCluster":
        """The cluster with item ``j`` appended."""
        mean, cov, cross = self.predictive(j)
        data, r = self.data, self.data.slices[j]
        factor = np.linalg.cholesky(cov)
        n, m = self.chol.shape[0], factor.shape[0]
        chol = np.zeros((n + m, n + m))
        chol[:n, :n], chol[n:, :n], chol[n:, n:] = self.chol, cross.T, factor
        proj = solve_triangular(factor, data.kernel[r] - cross.T @ self.proj, lower=True, check_finite=False)
        white = solve_triangular(factor, data.velocities[r] - mean, lower=True, check_finite=False)
        return BlockCluster(self.members + [j], data, np.concatenate([self.idx, data.rows[j]]), chol,
                        np.vstack([self.proj, proj]), np.vstack([self.white_v, white]))

    def without(self, j: int) -> "BlockCluster":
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
        return BlockCluster(self.members[:position] + self.members[position + 1:], data, self.idx[keep], chol,
                        np.vstack([self.proj[:a], proj]), np.vstack([self.white_v[:a], white]))


def sample_assignments(data, rng, s, cluster_type=BlockCluster):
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
    pad_items(data)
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
