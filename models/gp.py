"""Gaussian-process velocity field (3.21)-(3.23), (3.30)-(3.31).

A velocity field ``f_i : R^2 -> R^2`` is a GP with zero prior mean (the base
measure ``GP_0 = GP(0, c)`` of (3.20)), a squared-exponential kernel with unit
signal variance (Lemma 1 needs ``c(x, x) = I``; see docs/deviations.md, GP kernel) and independent x and y
outputs, so ``c(x, x') = k(x, x') I_2`` with

    k(x, x') = exp(-||x - x'||^2 / (2 ell^2)).

Both outputs share the kernel and the noise, hence one Cholesky factor of
``K(P, P) + diag(sigma_v^2)`` serves both.  Measurement noise may differ per
data point (measurements taken at different zoom levels, ``Sigma_v(l)``; see docs/deviations.md, (2.5)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_solve, get_lapack_funcs, solve_triangular

from sensorplan.models.errors import InputError
from sensorplan.models.validation import as_array

__all__ = ["se_kernel", "GaussianProcess", "fit_gp", "lower_solve"]

_TRTRS = get_lapack_funcs(("trtrs",), (np.zeros((1, 1)),))[0]


def lower_solve(chol: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``chol^{-1} rhs`` for a lower triangular float64 ``chol`` (n, n) and ``rhs`` (n,) or (n, m).

    The LAPACK call ``scipy.linalg.solve_triangular(chol, rhs, lower=True)`` makes (``trtrs``,
    with a C-ordered factor passed as its transpose), so the result is the same bit for bit,
    without that function's per-call input validation: the callers pass finite factors and
    right-hand sides they computed (these solves run once per particle set and field).
    """
    if rhs.size == 0:
        return solve_triangular(chol, rhs, lower=True)
    if chol.flags.f_contiguous:
        x, info = _TRTRS(chol, rhs, lower=1, trans=0)
    else:
        x, info = _TRTRS(chol.T, rhs, lower=0, trans=1)
    if info > 0:
        raise LinAlgError(f"singular matrix: resolution failed at diagonal {info - 1}")
    return x


def se_kernel(a, b, length_scale: float) -> np.ndarray:
    """Squared-exponential kernel matrix ``k(a_i, b_j)``, unit signal variance.

    Parameters
    ----------
    a : ndarray, shape (n, 2)
    b : ndarray, shape (m, 2)
    length_scale : float
        ``ell`` [m].

    Returns
    -------
    ndarray, shape (n, m)
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    sq = (
        np.sum(a**2, axis=1)[:, None]
        + np.sum(b**2, axis=1)[None, :]
        - 2.0 * a @ b.T
    )
    return np.exp(-np.maximum(sq, 0.0) / (2.0 * length_scale**2))


@dataclass(frozen=True)
class GaussianProcess:
    """Posterior GP of one velocity field given data ``E_i`` = (P_i, V_i) (3.32)-(3.33).

    Attributes
    ----------
    positions : ndarray, shape (n, 2)
        Measured positions ``P_i`` [m].
    velocities : ndarray, shape (n, 2)
        Measured velocities ``V_i`` [m/s].
    noise_var : ndarray, shape (n,)
        Velocity-noise variance of each measurement ``sigma_v^2`` [m^2/s^2].
    length_scale : float
        Kernel length scale ``ell`` [m].
    chol : ndarray, shape (n, n)
        Lower Cholesky factor of ``K(P, P) + diag(noise_var)``.
    alpha : ndarray, shape (n, 2)
        ``(K + diag(noise_var))^{-1} V``.
    """

    positions: np.ndarray
    velocities: np.ndarray
    noise_var: np.ndarray
    length_scale: float
    chol: np.ndarray
    alpha: np.ndarray

    @property
    def n(self) -> int:
        return self.positions.shape[0]

    def whitened_cross(self, x) -> np.ndarray:
        """``L^{-1} K(P, x)`` with ``L`` the Cholesky factor of ``A``: shape (n, m)."""
        return lower_solve(self.chol, se_kernel(self.positions, x, self.length_scale))

    def predict(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean (3.30) and latent variance (3.31) at positions ``x``.

        Parameters
        ----------
        x : array_like, shape (m, 2)

        Returns
        -------
        mean : ndarray, shape (m, 2)
            ``mu(x)`` [m/s].
        var : ndarray, shape (m,)
            Per-output variance; the covariance (3.31) is ``var * I_2``.
        """
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        if self.n == 0:
            return np.zeros((x.shape[0], 2)), np.ones(x.shape[0])
        kx = se_kernel(x, self.positions, self.length_scale)
        w = lower_solve(self.chol, kx.T)
        return kx @ self.alpha, np.maximum(1.0 - np.sum(w**2, axis=0), 0.0)

    def predict_cov(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean (m, 2) and per-output joint covariance (m, m) at ``x``."""
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        kxx = se_kernel(x, x, self.length_scale)
        if self.n == 0:
            return np.zeros((x.shape[0], 2)), kxx
        w = self.whitened_cross(x)
        mean = se_kernel(x, self.positions, self.length_scale) @ self.alpha
        return mean, kxx - w.T @ w

    def log_marginal_likelihood(self) -> float:
        """``log p(V | P)`` summed over both outputs (zero-mean GP prior)."""
        if self.n == 0:
            return 0.0
        logdet = 2.0 * np.sum(np.log(np.diag(self.chol)))
        fit = float(np.sum(self.velocities * self.alpha))
        return -0.5 * fit - logdet - self.n * np.log(2.0 * np.pi)

    def predictive_logpdf(self, positions, velocities, noise_var) -> float:
        """``log p(M_j | E_i)`` as the product (3.35) of per-point predictive densities.

        Each factor is ``N(z; mu(y), (var(y) + sigma_v^2) I_2)``: the latent
        variance (3.31) plus the noise of the new measurement ``z``.
        """
        mean, var = self.predict(positions)
        s = var + np.broadcast_to(np.asarray(noise_var, dtype=float), var.shape)
        r2 = np.sum((np.asarray(velocities, dtype=float).reshape(-1, 2) - mean) ** 2, axis=1)
        return float(np.sum(-0.5 * r2 / s - np.log(2.0 * np.pi * s)))


def fit_gp(positions, velocities, noise_var, length_scale: float) -> GaussianProcess:
    """Condition the zero-mean SE GP on velocity measurements (Cholesky-based).

    Parameters
    ----------
    positions : array_like, shape (n, 2)
    velocities : array_like, shape (n, 2)
    noise_var : float or array_like, shape (n,)
        ``sigma_v^2`` per measurement, > 0.
    length_scale : float
        ``ell`` > 0.
    """
    p = as_array("positions", positions).reshape(-1, 2)
    v = as_array("velocities", velocities).reshape(-1, 2)
    if v.shape != p.shape:
        raise InputError("velocities", f"expected shape {p.shape}, got {v.shape}")
    s2 = np.broadcast_to(as_array("noise_var", noise_var), (p.shape[0],)).copy()
    if np.any(s2 <= 0):
        raise InputError("noise_var", "must be positive")
    if not length_scale > 0:
        raise InputError("length_scale", "must be positive")
    a = se_kernel(p, p, length_scale) + np.diag(s2)
    chol = np.linalg.cholesky(a) if p.shape[0] else np.zeros((0, 0))
    alpha = cho_solve((chol, True), v) if p.shape[0] else np.zeros((0, 2))
    return GaussianProcess(p, v, s2, float(length_scale), chol, alpha)
