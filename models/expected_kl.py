"""DP-GP expected KL divergence of one velocity field: the closed form h_i (4.53)-(4.58).

For the GP ``f_i`` conditioned on ``E_i(k)`` and a set of points of interest
``X`` (L points), a new measurement ``m_j = (y, z)`` of a target at ``x``
turns the posterior ``N(m1, Sigma_1)`` of ``f_i(X)`` into ``N(m2, Sigma_2)``
with (per output, both outputs alike)

    Sigma_1 = K(X,X) - K(X,P) A^{-1} K(P,X),   A = K(P,P) + diag(sigma_v^2)   (4.55)
    R       = K(X,y) - K(X,P) A^{-1} K(P,y)                                   (4.57)
    Q       = Sigma_j(y) + sigma_v^2(l)                                       (4.58)
    Sigma_2 = Sigma_1 - R Q^{-1} R^T,  m2 - m1 = R Q^{-1} (z - mu_j(y))       (4.56)

so ``rho = R^T Sigma_1^{-1} R`` (a scalar per output) fixes everything:
``tr(Sigma_1^{-1} Sigma_2) = L - rho/Q`` and ``|Sigma_2|/|Sigma_1| = 1 - rho/Q``.
Averaged over ``z``, the KL divergence ``D(post || prior)`` (3.24) is, summed
over the two outputs,

* ``z ~ N(mu_j, Q)`` (the predictive density of z; default, ``"predictive"``):
  ``h = -ln(1 - rho/Q)``, the mutual information of ``f_i(X)`` and ``z``;
* ``z ~ N(mu_j, sigma_v^2)`` (as printed in (3.36)/(4.53), ``"print"``):
  ``h = -rho/Q - ln(1 - rho/Q) + rho sigma_v^2 / Q^2``, which is (4.54).

``(4.54)`` evaluates ``R``, ``Q`` at the true position ``x`` (the limit
``Sigma_x -> 0`` of (4.53)); :func:`expected_kl` averages over the measured
position ``y ~ N(x, Sigma_x)`` by Gauss-Hermite quadrature when ``Sigma_x > 0``.

Cost per particle: the factor of ``A`` is computed once per GP; bordering it by
the new row ``[K(y,P) L^{-T}, sqrt(Q)]`` is the rank update of the Cholesky
factor of ``A(k+1)`` and needs one triangular solve, ``O(n^2)``, instead of the
``O(n^3)`` inverse of ``A(k+1)`` in (4.56) (:func:`expected_kl_naive`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.gp import GaussianProcess, lower_solve, se_kernel

__all__ = ["KLPrecomputation", "precompute", "expected_kl", "expected_kl_levels", "expected_kl_naive",
           "MEASUREMENT_MODELS"]

MEASUREMENT_MODELS = ("predictive", "print")


@dataclass(frozen=True)
class KLPrecomputation:
    """What ``h_i`` needs from one GP and the points of interest, computed once.

    Attributes
    ----------
    gp : GaussianProcess
    interest : ndarray, shape (L, 2)
        Points of interest ``X``.
    whitened_interest : ndarray, shape (n, L)
        ``L_A^{-1} K(P, X)``.
    sigma1_chol : ndarray, shape (L, L)
        Lower Cholesky factor of ``Sigma_1`` (4.55).
    """

    gp: GaussianProcess
    interest: np.ndarray
    whitened_interest: np.ndarray
    sigma1_chol: np.ndarray


def precompute(gp: GaussianProcess, interest, jitter: float = 0.0) -> KLPrecomputation:
    """Factor ``Sigma_1`` (4.55) of the GP at the points of interest ``X`` (L, 2).

    ``jitter`` is added to the diagonal; if the factorisation still fails
    (points of interest closer than the length scale allows), 1e-10 is added.
    """
    x = np.asarray(interest, dtype=float).reshape(-1, 2)
    if x.shape[0] == 0:
        raise InputError("interest", "need at least one point of interest")
    kxx = se_kernel(x, x, gp.length_scale)
    w = gp.whitened_cross(x) if gp.n else np.zeros((0, x.shape[0]))
    sigma1 = kxx - w.T @ w + jitter * np.eye(x.shape[0])
    try:
        chol = np.linalg.cholesky(sigma1)
    except np.linalg.LinAlgError:
        chol = np.linalg.cholesky(sigma1 + 1e-10 * np.eye(x.shape[0]))
    return KLPrecomputation(gp, x, w, chol)


def _h_from_rho(rho, q, noise_var, measurement):
    ratio = np.clip(rho / q, 0.0, 1.0 - 1e-15)
    if measurement == "predictive":
        return -np.log1p(-ratio)
    if measurement == "print":
        return -ratio - np.log1p(-ratio) + rho * noise_var / q**2
    raise InputError("measurement", f"expected one of {MEASUREMENT_MODELS}, got {measurement!r}")


def _rho_at(pre: KLPrecomputation, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rho = R^T Sigma_1^{-1} R`` (4.57) and the latent variance ``Sigma_j(y)`` at the positions ``y`` (m, 2).

    O(n^2 + nL + L^2) per position; the noise of the measurement enters only
    through ``Q = Sigma_j(y) + sigma_v^2`` (4.58), so one call serves every zoom level.
    """
    gp = pre.gp
    k_xy = se_kernel(pre.interest, y, gp.length_scale)  # (L, m)
    if gp.n:
        v = gp.whitened_cross(y)  # new Cholesky row of A(k+1): one triangular solve, O(n^2)
        r = k_xy - pre.whitened_interest.T @ v  # (4.57)
        latent = 1.0 - np.sum(v**2, axis=0)  # Q - sigma_v^2 (4.58), Q = squared new diagonal entry
    else:
        r, latent = k_xy, np.ones(y.shape[0])
    u = lower_solve(pre.sigma1_chol, r)
    return np.sum(u**2, axis=0), latent


def _h_at(pre: KLPrecomputation, y: np.ndarray, noise_var: float, measurement: str) -> np.ndarray:
    """(4.54) with ``R``, ``Q`` at the positions ``y`` (m, 2)."""
    rho, latent = _rho_at(pre, y)
    # Two independent outputs: twice the per-output 1/2 [...] of (4.54).
    return _h_from_rho(rho, latent + noise_var, noise_var, measurement)


def expected_kl_levels(pre: KLPrecomputation, positions, noise_vars, measurement: str = "predictive") -> np.ndarray:
    """:func:`expected_kl` with ``Sigma_x = 0`` at several measurement noises (zoom levels) at once.

    Parameters
    ----------
    pre : KLPrecomputation
    positions : array_like, shape (m, 2)
        Particle positions [m].
    noise_vars : sequence of float, length Z
        ``sigma_v^2(l)`` of each zoom level [m^2/s^2], each > 0.
    measurement : {"predictive", "print"}

    Returns
    -------
    ndarray, shape (Z, m)
        Row ``l`` equals ``expected_kl(pre, positions, noise_vars[l])`` bit for bit; ``R`` and
        ``rho`` (4.57) are computed once for all levels.
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not all(nv > 0 for nv in noise_vars):
        raise InputError("noise_vars", "must all be positive")
    rho, latent = _rho_at(pre, x)
    return np.stack([_h_from_rho(rho, latent + nv, nv, measurement) for nv in noise_vars])


def expected_kl(
    pre: KLPrecomputation,
    positions,
    noise_var: float,
    position_var: float = 0.0,
    measurement: str = "predictive",
    order: int = 5,
) -> np.ndarray:
    """``h_i[x]`` (4.53)-(4.58) at every particle position, total over both outputs.

    Parameters
    ----------
    pre : KLPrecomputation
        From :func:`precompute`.
    positions : array_like, shape (m, 2)
        Particle positions ``x_jis(k+1^-)`` [m].
    noise_var : float
        Velocity-noise variance of the next measurement ``sigma_v^2(l)`` [m^2/s^2].
    position_var : float
        Position-noise variance ``sigma_x^2(l)`` [m^2] (``Sigma_x = sigma_x^2 I``);
        0 gives (4.54) exactly, > 0 averages over ``y ~ N(x, Sigma_x)`` with an
        ``order`` x ``order`` Gauss-Hermite rule.
    measurement : {"predictive", "print"}
        Distribution of ``z`` in the expectation (see module docstring).

    Returns
    -------
    ndarray, shape (m,)
        ``h_i >= 0`` [nats].
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not noise_var > 0:
        raise InputError("noise_var", "must be positive")
    if position_var < 0:
        raise InputError("position_var", "must be non-negative")
    if position_var == 0:
        return _h_at(pre, x, noise_var, measurement)
    nodes, weights = np.polynomial.hermite_e.hermegauss(order)
    weights = weights / weights.sum()
    dx, dy = np.meshgrid(nodes, nodes, indexing="ij")
    offsets = np.sqrt(position_var) * np.column_stack([dx.ravel(), dy.ravel()])
    w2 = np.outer(weights, weights).ravel()
    ys = (x[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    h = _h_at(pre, ys, noise_var, measurement).reshape(x.shape[0], -1)
    return h @ w2


def expected_kl_naive(gp: GaussianProcess, interest, position, noise_var: float, measurement: str = "predictive") -> float:
    """(4.54)-(4.58) literally, with dense inverses of ``A(k)`` and ``A(k+1)``: O(n^3).

    Reference for tests and the benchmark; ``position`` is one (2,) point
    (``Sigma_x = 0``).  Total over both outputs.
    """
    x = np.asarray(interest, dtype=float).reshape(-1, 2)
    y = np.asarray(position, dtype=float).reshape(1, 2)
    ell = gp.length_scale
    p1 = gp.positions
    p2 = np.vstack([p1, y])
    a1 = se_kernel(p1, p1, ell) + np.diag(gp.noise_var)
    a2 = se_kernel(p2, p2, ell) + np.diag(np.append(gp.noise_var, noise_var))
    a1_inv, a2_inv = np.linalg.inv(a1), np.linalg.inv(a2)
    kxx = se_kernel(x, x, ell)
    s1 = kxx - se_kernel(x, p1, ell) @ a1_inv @ se_kernel(p1, x, ell)  # (4.55)
    s2 = kxx - se_kernel(x, p2, ell) @ a2_inv @ se_kernel(p2, x, ell)  # (4.56)
    r = se_kernel(x, y, ell) - se_kernel(x, p1, ell) @ a1_inv @ se_kernel(p1, y, ell)  # (4.57)
    sigma_j = 1.0 - (se_kernel(y, p1, ell) @ a1_inv @ se_kernel(p1, y, ell))[0, 0]
    q = sigma_j + noise_var  # (4.58)
    s1_inv = np.linalg.inv(s1)
    n_x = x.shape[0]
    logdet_ratio = np.linalg.slogdet(s2)[1] - np.linalg.slogdet(s1)[1]
    quad = (r.T @ s1_inv @ r)[0, 0] / q  # tr(Q^-1 R^T S1^-1 R) for one output
    if measurement == "predictive":
        per_output = 0.5 * (np.trace(s1_inv @ s2) - logdet_ratio - n_x + quad)
    elif measurement == "print":
        per_output = 0.5 * (np.trace(s1_inv @ s2) - logdet_ratio - n_x + quad * noise_var / q)
    else:
        raise InputError("measurement", f"expected one of {MEASUREMENT_MODELS}, got {measurement!r}")
    return 2.0 * per_output
