"""Slow reference of the DP-GP collapsed Gibbs sampler: every change refactors from scratch.

The sampler of the first implementation (remove the item, then reassign it,
refactoring the changed fields), kept to check the block-updated sampler of
:mod:`sensorplan.solvers.camera.dpgp` and to time it against.  Kept samples
are scored by ``GibbsData.log_posterior`` in both.
"""
import numpy as np
from scipy.linalg import solve_triangular


def _log_gaussian(v, mean, cov):
    chol = np.linalg.cholesky(cov)
    r = solve_triangular(chol, v - mean, lower=True, check_finite=False)
    return float(-0.5 * np.sum(r**2) - 2.0 * np.sum(np.log(np.diag(chol))) - v.shape[0] * np.log(2 * np.pi))


class RefactoringCluster:
    """Cholesky factor of the members' stacked data, refactored after every change."""

    def __init__(self, members, data):
        self.members, self.data = members, data
        idx = np.concatenate([data.rows[j] for j in members])
        self.idx = idx
        self.chol = np.linalg.cholesky(data.kernel[np.ix_(idx, idx)] + np.diag(data.noise_var[idx]))
        self.white_v = solve_triangular(self.chol, data.velocities[idx], lower=True, check_finite=False)
        self.log_marginal = float(-0.5 * np.sum(self.white_v**2) - 2.0 * np.sum(np.log(np.diag(self.chol)))
                                  - idx.size * np.log(2 * np.pi))

    @classmethod
    def single(cls, j, data):
        return cls([j], data)

    def log_predictive(self, j):
        """``log p(V_j | P_j, E_k)`` given the members other than ``j``."""
        if j in self.members:
            return self.without(j).log_predictive(j)
        kernel, r = self.data.kernel, self.data.rows[j]
        w = solve_triangular(self.chol, kernel[np.ix_(self.idx, r)], lower=True, check_finite=False)
        cov = kernel[np.ix_(r, r)] - w.T @ w + np.diag(self.data.noise_var[r])
        return _log_gaussian(self.data.velocities[r], w.T @ self.white_v, cov)

    @staticmethod
    def log_predictives(clusters, j):
        return np.array([c.log_predictive(j) for c in clusters])

    def joined(self, j):
        return RefactoringCluster(self.members + [j], self.data)

    def without(self, j):
        return RefactoringCluster([m for m in self.members if m != j], self.data)


def sample_assignments(data, rng, s):
    """The Gibbs chain of the first implementation; returns (kept partition, its log posterior)."""
    n_items = len(data.slices)
    log_new = [data.log_prior_marginal(j) for j in range(n_items)]
    clusters = []
    label = np.full(n_items, -1)

    def assign(j):
        logp = [np.log(len(c.members)) + c.log_predictive(j) for c in clusters]
        logp.append(np.log(s.alpha) + log_new[j])
        logp = np.array(logp)
        prob = np.exp(logp - logp.max())
        k = int(rng.choice(len(prob), p=prob / prob.sum()))
        if k == len(clusters):
            clusters.append(RefactoringCluster([j], data))
        else:
            clusters[k] = RefactoringCluster(clusters[k].members + [j], data)
        label[j] = k

    def remove(j):
        k = label[j]
        members = [m for m in clusters[k].members if m != j]
        if members:
            clusters[k] = RefactoringCluster(members, data)
        else:
            clusters.pop(k)
            label[label > k] -= 1
        label[j] = -1

    for j in rng.permutation(n_items):
        assign(int(j))
    best, best_lp = None, -np.inf
    total = s.burn_in + s.samples * s.thinning
    for sweep in range(1, total + 1):
        for j in rng.permutation(n_items):
            remove(int(j))
            assign(int(j))
        if sweep > s.burn_in and (sweep - s.burn_in) % s.thinning == 0:
            lp = data.log_posterior([c.members for c in clusters], s.alpha)
            if lp > best_lp:
                best, best_lp = [list(c.members) for c in clusters], lp
    return best, best_lp
