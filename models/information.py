"""Information measures of Chapter 3: (3.1)-(3.10), (3.12), (3.16)-(3.18).

Three groups of functions, all in nats (natural logarithm):

* **Discrete distributions** (numpy): :func:`entropy` (3.1),
  :func:`conditional_entropy`, :func:`renyi_divergence` (3.3),
  :func:`kl_divergence` (3.5), :func:`mutual_information`,
  :func:`conditional_mutual_information` (3.7) and
  :func:`cauchy_schwarz_divergence` (3.9). A distribution is an array whose
  *last* axis holds the probabilities; leading axes are a batch, so
  ``entropy(P)`` of an ``(M, n)`` array returns the ``M`` entropies. The
  convention ``0 log 0 = 0`` holds everywhere.
* **Gaussian closed forms** (numpy): differential entropy (3.2)
  :func:`gaussian_entropy`, :func:`gaussian_kl` (3.6),
  :func:`gaussian_renyi_divergence` (3.4) and
  :func:`gaussian_cauchy_schwarz_divergence` (3.10).
* **Expected information values** for a discrete sensor model
  ``likelihood[theta, z] = p(z | theta, e)`` at a known condition ``e``: the
  posterior table (3.13)/(3.15), the expected KL divergence (3.12), the
  expected Renyi divergence (3.16), the expected conditional mutual
  information (3.17) and the expected Cauchy-Schwarz divergence (3.18).

CasADi versions (``casadi_*`` and :func:`expected_cmi_function`) build
symbolic expressions for planners that need derivatives; they are checked
against closed-form gradients in ``sensorplan verify`` (module
:mod:`sensorplan.studies.checks.information`).

Inputs are validated at this boundary: a distribution must be finite,
non-negative and sum to one within :data:`SUM_TOLERANCE`; a violation raises
:class:`~sensorplan.models.errors.InputError` naming the argument. Accepted
inputs are renormalised exactly before use.

Notes
-----
(3.9)-(3.10) define the Cauchy-Schwarz divergence as
``log(sum p^2 sum q^2 / (sum p q)^2)``, which is twice the divergence of
Principe et al. (their form has a factor 1/2). The toolkit follows the print.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy import special

from sensorplan.models import validation
from sensorplan.models.errors import InputError

SUM_TOLERANCE = 1e-8
"""Largest accepted ``|sum(p) - 1|`` of a distribution."""

# Below this |(alpha - 1) log(p/q)| the Renyi sum is evaluated as
# log1p(sum p expm1(.)) to keep full accuracy as alpha -> 1.
_RENYI_SERIES_LIMIT = 0.5


# --------------------------------------------------------------------------
# boundary checks
# --------------------------------------------------------------------------
def distribution(field: str, value, axis_size: int | None = None) -> np.ndarray:
    """Validate a (batch of) probability mass function(s) along the last axis.

    Parameters
    ----------
    field : str
        Argument name used in the error message.
    value : array_like, shape (..., n)
        Probabilities; every slice along the last axis must sum to 1.
    axis_size : int, optional
        Required length ``n`` of the last axis.

    Returns
    -------
    ndarray, shape (..., n)
        The input divided by its sums (removes rounding residue).

    Raises
    ------
    InputError
        Not an array of numbers, empty, negative entries, or a sum off 1 by
        more than :data:`SUM_TOLERANCE`.
    """
    p = validation.as_array(field, value)
    if p.ndim == 0 or p.shape[-1] == 0:
        raise InputError(field, f"expected a non-empty probability vector, got shape {p.shape}")
    if axis_size is not None and p.shape[-1] != axis_size:
        raise InputError(field, f"expected {axis_size} probabilities, got {p.shape[-1]}")
    if np.any(p < 0):
        raise InputError(field, f"probabilities must be non-negative (min {p.min():.3g})")
    total = p.sum(axis=-1, keepdims=True)
    worst = float(np.max(np.abs(total - 1.0)))
    if worst > SUM_TOLERANCE:
        raise InputError(field, f"probabilities must sum to 1 (off by {worst:.3g})")
    return p / total


def _pair(p, q, p_field: str = "p", q_field: str = "q") -> tuple[np.ndarray, np.ndarray]:
    p_ = distribution(p_field, p)
    q_ = distribution(q_field, q)
    if p_.shape != q_.shape:
        raise InputError(q_field, f"shape {q_.shape} does not match {p_field} shape {p_.shape}")
    return p_, q_


def _joint(field: str, value, ndim: int) -> np.ndarray:
    """A joint PMF table with ``ndim`` axes, non-negative, total mass 1."""
    table = validation.as_array(field, value, ndim=ndim)
    if table.size == 0:
        raise InputError(field, "expected a non-empty table")
    if np.any(table < 0):
        raise InputError(field, f"probabilities must be non-negative (min {table.min():.3g})")
    total = float(table.sum())
    if abs(total - 1.0) > SUM_TOLERANCE:
        raise InputError(field, f"probabilities must sum to 1 (off by {abs(total - 1.0):.3g})")
    return table / total


def likelihood_table(field: str, value, n_theta: int | None = None) -> np.ndarray:
    """Validate a sensor model ``L[theta, z] = p(z | theta, e)`` (each row a PMF over z)."""
    table = validation.as_array(field, value, ndim=2)
    if n_theta is not None and table.shape[0] != n_theta:
        raise InputError(field, f"expected {n_theta} rows (one per value of theta), got {table.shape[0]}")
    return distribution(field, table)


def _alpha(alpha) -> float:
    a = validation.as_float("alpha", alpha)
    if not np.isfinite(a) or a <= 0:
        raise InputError("alpha", f"the Renyi order must be finite and > 0, got {alpha!r}")
    return a


def _out(value: np.ndarray):
    """A Python float for a single distribution, an array for a batch."""
    return float(value) if np.ndim(value) == 0 else value


# --------------------------------------------------------------------------
# discrete measures, unchecked kernels on the last axis
# --------------------------------------------------------------------------
def _entropy(p):
    return special.entr(p).sum(axis=-1)


def _log(x):
    with np.errstate(divide="ignore"):
        return np.log(x)


def _kl_terms(p, log_q):
    """Termwise ``p log(p/q) - p + q >= 0`` from ``log q`` (no underflow of ``q`` or ``p/q``).

    With ``u = log(p/q)`` a term is ``p (u - 1 + e^-u)``, written
    ``p (u + expm1(-u))`` so it is exactly 0 at ``p = q`` and never negative;
    for ``u < -1`` (``q`` far above ``p``) the direct form cannot cancel.
    """
    positive = p > 0
    with np.errstate(invalid="ignore", over="ignore"):
        u = np.where(positive, _log(np.where(positive, p, 1.0)) - log_q, 0.0)
        near = p * (u + np.expm1(-u))
        far = p * u - p + np.exp(log_q)
    return np.where(positive, np.where(u > -1.0, near, far), np.exp(log_q))


def _kl(p, q):
    # the -p + q of the terms sum to zero for normalised p and q
    return _kl_terms(p, _log(q)).sum(axis=-1)


def _renyi(p, q, alpha):
    if alpha == 1.0:
        return _kl(p, q)
    d = alpha - 1.0
    support = p > 0
    blocked = support & (q == 0)          # p^a q^(1-a) is 0 (a < 1) or inf (a > 1)
    ok = support & ~blocked
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        log_ratio = np.where(ok, np.log(np.where(ok, p, 1.0)) - np.log(np.where(ok, q, 1.0)), 0.0)
        scaled = d * log_ratio
        # sum p^a q^(1-a) = sum p e^{d r} = 1 + sum_ok p expm1(d r) - sum_blocked p
        series = np.log1p(np.sum(np.where(ok, p * np.expm1(scaled), 0.0), axis=-1)
                          - np.sum(np.where(blocked, p, 0.0), axis=-1)) / d
        exponent = np.where(ok, alpha * np.log(np.where(ok, p, 1.0))
                            + (1.0 - alpha) * np.log(np.where(ok, q, 1.0)), -np.inf)
        direct = special.logsumexp(exponent, axis=-1) / d
    small = np.max(np.abs(scaled), axis=-1, initial=0.0) < _RENYI_SERIES_LIMIT
    value = np.where(small, series, direct)
    if alpha > 1.0:
        value = np.where(np.any(blocked, axis=-1), np.inf, value)
    return value


def _cauchy_schwarz(p, q):
    lp, lq = _log(p), _log(q)
    return (special.logsumexp(2.0 * lp, axis=-1) + special.logsumexp(2.0 * lq, axis=-1)
            - 2.0 * special.logsumexp(lp + lq, axis=-1))


# --------------------------------------------------------------------------
# discrete measures, public
# --------------------------------------------------------------------------
def entropy(p):
    """Shannon entropy (3.1), ``H = -sum p log p`` in nats, with ``0 log 0 = 0``.

    Parameters
    ----------
    p : array_like, shape (..., n)
        Probability mass function(s) along the last axis.

    Returns
    -------
    float or ndarray, shape (...)
        ``0 <= H <= log n``.
    """
    return _out(_entropy(distribution("p", p)))


def kl_divergence(p, q):
    """Kullback-Leibler divergence (3.5), ``D_KL(p || q) = sum p log(p / q)``.

    Parameters
    ----------
    p, q : array_like, shape (..., n)
        PMFs of the same shape (``p`` the posterior, ``q`` the prior).

    Returns
    -------
    float or ndarray, shape (...)
        ``>= 0``, zero iff ``p == q``; ``inf`` when ``p > 0`` where ``q = 0``.
    """
    p_, q_ = _pair(p, q)
    return _out(_kl(p_, q_))


def renyi_divergence(p, q, alpha):
    """Renyi divergence of order ``alpha`` (3.3).

    ``D_alpha(p || q) = log(sum p^alpha q^(1 - alpha)) / (alpha - 1)``; the
    limit ``alpha -> 1`` is the KL divergence (3.5) and is returned for
    ``alpha == 1``. Near ``alpha = 1`` the sum is evaluated as
    ``log1p(sum p expm1((alpha - 1) log(p/q)))`` so the limit is approached
    without cancellation.

    Parameters
    ----------
    p, q : array_like, shape (..., n)
        PMFs of the same shape.
    alpha : float
        Order, ``alpha > 0``.

    Returns
    -------
    float or ndarray, shape (...)
        ``>= 0``; ``inf`` for ``alpha > 1`` when ``p > 0`` where ``q = 0``, and
        for ``alpha < 1`` when the supports are disjoint.
    """
    a = _alpha(alpha)
    p_, q_ = _pair(p, q)
    return _out(_renyi(p_, q_, a))


def cauchy_schwarz_divergence(p, q):
    """Cauchy-Schwarz divergence (3.9), ``log(sum p^2 sum q^2 / (sum p q)^2)``.

    This is the print's definition, twice the one of Principe et al.

    Parameters
    ----------
    p, q : array_like, shape (..., n)
        PMFs of the same shape.

    Returns
    -------
    float or ndarray, shape (...)
        ``>= 0`` (Cauchy-Schwarz inequality), zero iff ``p == q``; ``inf`` for
        disjoint supports.
    """
    p_, q_ = _pair(p, q)
    return _out(_cauchy_schwarz(p_, q_))


def conditional_entropy(joint):
    """Conditional entropy ``H(theta | y) = -sum p(theta, y) log p(theta | y)``.

    Parameters
    ----------
    joint : array_like, shape (n_theta, n_y)
        Joint PMF ``p(theta, y)``; the *second* axis is conditioned on.

    Returns
    -------
    float
        ``0 <= H(theta | y) <= H(theta)``.
    """
    table = _joint("joint", joint, ndim=2)
    p_y = table.sum(axis=0, keepdims=True)
    conditional = np.divide(table, p_y, out=np.zeros_like(table), where=p_y > 0)
    return float(-special.xlogy(table, conditional).sum())


def mutual_information(joint):
    """Mutual information ``I(theta; z) = D_KL(p(theta, z) || p(theta) p(z))``.

    Parameters
    ----------
    joint : array_like, shape (n_theta, n_z)
        Joint PMF ``p(theta, z)``.

    Returns
    -------
    float
        ``0 <= I <= min(H(theta), H(z))``.
    """
    table = _joint("joint", joint, ndim=2)
    log_product = _log(table.sum(axis=1))[:, None] + _log(table.sum(axis=0))[None, :]
    return float(_kl_terms(table, log_product).sum())


def conditional_mutual_information(joint):
    """Conditional mutual information (3.7), ``I(theta; z | y)``.

    ``I(theta; z | y) = sum p(theta, z, y) log[p(theta, z | y) / (p(theta | y) p(z | y))]
    = H(theta | y) - H(theta | z, y)``, evaluated as a sum of non-negative
    terms ``p log(p / r) - p + r`` with ``p = p(theta, z, y)`` and
    ``r = p(theta, y) p(z, y) / p(y)``, formed in logarithms (no underflow).

    Parameters
    ----------
    joint : array_like, shape (n_theta, n_z, n_y)
        Joint PMF ``p(theta, z, y)``, axes in the order of ``I(theta; z | y)``.

    Returns
    -------
    float
        ``0 <= I(theta; z | y) <= H(theta | y)``.
    """
    table = _joint("joint", joint, ndim=3)
    log_p_y = _log(table.sum(axis=(0, 1)))
    log_p_theta_y = _log(table.sum(axis=1))       # (n_theta, n_y)
    log_p_z_y = _log(table.sum(axis=0))           # (n_z, n_y)
    with np.errstate(invalid="ignore"):
        log_independent = log_p_theta_y[:, None, :] + log_p_z_y[None, :, :] - log_p_y
    # where p(y) = 0 the whole slice is zero and contributes nothing
    log_independent = np.where(np.isnan(log_independent), -np.inf, log_independent)
    return float(_kl_terms(table, log_independent).sum())


# --------------------------------------------------------------------------
# Gaussian closed forms
# --------------------------------------------------------------------------
def _gaussian(mean_field: str, cov_field: str, mean, cov, k: int | None = None):
    mu = np.atleast_1d(validation.as_array(mean_field, mean))
    if mu.ndim != 1:
        raise InputError(mean_field, f"expected a vector, got shape {mu.shape}")
    if k is not None and mu.size != k:
        raise InputError(mean_field, f"expected {k} entries, got {mu.size}")
    S = validation.symmetric_psd(cov_field, cov, n=mu.size, definite=True)
    return mu, S


def _logdet(S):
    return 2.0 * np.sum(np.log(np.diag(np.linalg.cholesky(S))))


def gaussian_entropy(cov):
    """Differential entropy (3.2) of ``N(mu, cov)``: ``0.5 log det(2 pi e cov)``.

    Parameters
    ----------
    cov : array_like, shape (k, k)
        Symmetric positive definite covariance (a scalar for ``k = 1``).

    Returns
    -------
    float
        Entropy in nats (may be negative).
    """
    S = validation.symmetric_psd("cov", cov, definite=True)
    k = S.shape[0]
    return float(0.5 * (k * np.log(2.0 * np.pi * np.e) + _logdet(S)))


def gaussian_kl(mu0, S0, mu1, S1):
    """KL divergence (3.6) ``D(N(mu0, S0) || N(mu1, S1))``.

    ``0.5 [tr(S1^-1 S0) + (mu1 - mu0)' S1^-1 (mu1 - mu0) - k + log det S1 - log det S0]``.

    Parameters
    ----------
    mu0, mu1 : array_like, shape (k,)
        Means.
    S0, S1 : array_like, shape (k, k)
        Symmetric positive definite covariances.

    Returns
    -------
    float
        ``>= 0``, zero iff the two Gaussians are equal.
    """
    m0, C0 = _gaussian("mu0", "S0", mu0, S0)
    m1, C1 = _gaussian("mu1", "S1", mu1, S1, k=m0.size)
    L1 = np.linalg.cholesky(C1)
    A = np.linalg.solve(L1, np.linalg.solve(L1, C0).T)          # L1^-1 C0 L1^-T
    w = np.linalg.solve(L1, m1 - m0)
    value = 0.5 * (np.trace(A) + w @ w - m0.size + _logdet(C1) - _logdet(C0))
    return float(value)


def _relative_spectrum(C0, C1):
    """Eigen-decomposition of ``L1^-1 (C1 - C0) L1^-T`` with ``C1 = L1 L1'``."""
    L1 = np.linalg.cholesky(C1)
    M = np.linalg.solve(L1, np.linalg.solve(L1, C1 - C0).T)
    lam, U = np.linalg.eigh(0.5 * (M + M.T))
    return L1, lam, U


def gaussian_renyi_divergence(mu0, S0, mu1, S1, alpha):
    """Renyi divergence (3.4) of order ``alpha`` between ``N(mu0, S0)`` and ``N(mu1, S1)``.

    With ``S_a = alpha S1 + (1 - alpha) S0`` (Gil, Alajaji and Linder 2013):
    ``D_a = alpha/2 dmu' S_a^-1 dmu - log(det S_a / (det S0^(1-a) det S1^a)) / (2 (a - 1))``.
    It is evaluated on the spectrum ``lambda`` of ``L1^-1 (S1 - S0) L1^-T``
    (``S1 = L1 L1'``): the log-det term is
    ``-0.5 sum[log1p((a - 1) lambda) / (a - 1) + log(1 - lambda)]``, exact as
    ``alpha -> 1`` where it becomes :func:`gaussian_kl`.

    Parameters
    ----------
    mu0, mu1 : array_like, shape (k,)
    S0, S1 : array_like, shape (k, k)
        Symmetric positive definite covariances.
    alpha : float
        Order, ``alpha > 0``.

    Returns
    -------
    float
        ``>= 0``; ``inf`` when ``S_a`` is not positive definite (``alpha > 1``).
    """
    a = _alpha(alpha)
    m0, C0 = _gaussian("mu0", "S0", mu0, S0)
    m1, C1 = _gaussian("mu1", "S1", mu1, S1, k=m0.size)
    d = a - 1.0
    L1, lam, U = _relative_spectrum(C0, C1)
    scale = 1.0 + d * lam                       # spectrum of L1^-1 S_a L1^-T
    if np.any(scale <= 0):
        return float("inf")
    w = U.T @ np.linalg.solve(L1, m1 - m0)
    log1p_over_d = lam if d == 0 else np.log1p(d * lam) / d
    value = 0.5 * a * np.sum(w * w / scale) - 0.5 * np.sum(log1p_over_d + np.log1p(-lam))
    return float(value)


def gaussian_cauchy_schwarz_divergence(mu0, S0, mu1, S1):
    """Cauchy-Schwarz divergence (3.10) between ``N(mu0, S0)`` and ``N(mu1, S1)``.

    Uses ``int N(x; m0, S0) N(x; m1, S1) dx = N(m0; m1, S0 + S1)``:
    ``D_CS = logdet(2 pi (S0 + S1)) + dmu' (S0 + S1)^-1 dmu
    - 0.5 logdet(4 pi S0) - 0.5 logdet(4 pi S1)``.

    Parameters
    ----------
    mu0, mu1 : array_like, shape (k,)
    S0, S1 : array_like, shape (k, k)
        Symmetric positive definite covariances.

    Returns
    -------
    float
        ``>= 0``, zero iff the two Gaussians are equal.
    """
    m0, C0 = _gaussian("mu0", "S0", mu0, S0)
    m1, C1 = _gaussian("mu1", "S1", mu1, S1, k=m0.size)
    k = m0.size
    Ls = np.linalg.cholesky(C0 + C1)
    w = np.linalg.solve(Ls, m1 - m0)
    value = (k * np.log(2.0 * np.pi) + _logdet(C0 + C1) + w @ w
             - 0.5 * (k * np.log(4.0 * np.pi) + _logdet(C0))
             - 0.5 * (k * np.log(4.0 * np.pi) + _logdet(C1)))
    return float(value)


# --------------------------------------------------------------------------
# expected information values for a discrete sensor model
# --------------------------------------------------------------------------
def _prior_and_likelihood(prior, likelihood):
    L = likelihood_table("likelihood", likelihood)
    return distribution("prior", prior, axis_size=L.shape[0]), L


def _measurement_table(prior, L):
    """``joint[..., theta, z]``, ``p_z[..., z]`` and ``posterior[..., z, theta]`` (3.13)/(3.15)."""
    joint = prior[..., :, None] * L
    p_z = joint.sum(axis=-2)
    ratio = np.divide(joint, p_z[..., None, :], out=np.zeros_like(joint),
                      where=p_z[..., None, :] > 0)
    posterior = np.swapaxes(ratio, -1, -2)
    # a measurement of probability zero carries weight zero; give it the prior
    posterior = np.where((p_z > 0)[..., :, None], posterior, prior[..., None, :])
    return joint, p_z, posterior


def measurement_posteriors(prior, likelihood):
    """Predicted measurement PMF and the posterior for every measurement (3.13)-(3.15).

    Parameters
    ----------
    prior : array_like, shape (..., n_theta)
        Prior ``p(theta | M^{k-1}, e)``.
    likelihood : array_like, shape (n_theta, n_z)
        Sensor model ``p(z | theta, e)``; each row sums to one.

    Returns
    -------
    p_z : ndarray, shape (..., n_z)
        ``p(z | M^{k-1}, e) = sum_theta p(z | theta, e) p(theta | M^{k-1}, e)``.
    posterior : ndarray, shape (..., n_z, n_theta)
        ``posterior[..., z, :] = p(theta | z, M^{k-1}, e)`` (3.15); rows of
        measurements with ``p_z = 0`` hold the prior.
    """
    p, L = _prior_and_likelihood(prior, likelihood)
    _, p_z, posterior = _measurement_table(p, L)
    return p_z, posterior


def expected_kl_divergence(prior, likelihood):
    """Expected KL divergence (3.12) of the posterior from the prior.

    ``E_z D_KL[p(theta | z, e) || p(theta | e)] = sum_z p(z | e) D_KL(...)``,
    evaluated as ``D_KL(p(theta, z | e) || p(theta | e) p(z | e))``. For a
    discrete sensor this equals the expected conditional mutual information
    (3.17).

    Parameters
    ----------
    prior : array_like, shape (..., n_theta)
    likelihood : array_like, shape (n_theta, n_z)
        ``p(z | theta, e)``.

    Returns
    -------
    float or ndarray, shape (...)
    """
    p, L = _prior_and_likelihood(prior, likelihood)
    joint, p_z, _ = _measurement_table(p, L)
    log_independent = _log(p)[..., :, None] + _log(p_z)[..., None, :]
    return _out(_kl_terms(joint, log_independent).sum(axis=(-2, -1)))


def expected_renyi_divergence(prior, likelihood, alpha):
    """Expected Renyi divergence (3.16), ``sum_z p(z | e) D_alpha[p(theta | z, e) || p(theta | e)]``.

    Parameters
    ----------
    prior : array_like, shape (..., n_theta)
    likelihood : array_like, shape (n_theta, n_z)
    alpha : float
        Order, ``alpha > 0``.

    Returns
    -------
    float or ndarray, shape (...)
    """
    a = _alpha(alpha)
    p, L = _prior_and_likelihood(prior, likelihood)
    _, p_z, posterior = _measurement_table(p, L)
    per_z = _renyi(posterior, np.broadcast_to(p[..., None, :], posterior.shape), a)
    return _out(np.sum(np.where(p_z > 0, p_z * per_z, 0.0), axis=-1))


def expected_cauchy_schwarz_divergence(prior, likelihood):
    """Expected Cauchy-Schwarz divergence (3.18), ``sum_z p(z | e) D_CS[p(theta | z, e), p(theta | e)]``.

    (3.18) prints the outer integral against ``dz`` only; the expectation
    (its first line) weighs by ``p(z | e)``, as implemented here.

    Parameters
    ----------
    prior : array_like, shape (..., n_theta)
    likelihood : array_like, shape (n_theta, n_z)

    Returns
    -------
    float or ndarray, shape (...)
    """
    p, L = _prior_and_likelihood(prior, likelihood)
    _, p_z, posterior = _measurement_table(p, L)
    per_z = _cauchy_schwarz(posterior, p[..., None, :])
    return _out(np.sum(np.where(p_z > 0, p_z * per_z, 0.0), axis=-1))


def expected_conditional_mutual_information(prior, likelihood):
    """Expected conditional mutual information (3.17) = V_i of (4.8).

    ``H(theta | e) - sum_z p(z | e) H(theta | z, e)``, with the posteriors of
    (3.15).

    Parameters
    ----------
    prior : array_like, shape (..., n_theta)
        ``p(theta | M^{k-1}, e)``.
    likelihood : array_like, shape (n_theta, n_z)
        ``p(z | theta, e)``.

    Returns
    -------
    float or ndarray, shape (...)
        ``0 <= value <= H(theta | e)`` up to rounding (about 1e-16).
    """
    p, L = _prior_and_likelihood(prior, likelihood)
    _, p_z, posterior = _measurement_table(p, L)
    return _out(_entropy(p) - np.sum(p_z * _entropy(posterior), axis=-1))


# --------------------------------------------------------------------------
# CasADi expressions (SX, MX or DM column vectors)
# --------------------------------------------------------------------------
def casadi_xlogy(x, y):
    """``x log y`` with the value 0 where ``x <= 0`` (so ``0 log 0 = 0``)."""
    return ca.if_else(x > 0, x * ca.log(y), 0)


def casadi_entropy(p):
    """Shannon entropy (3.1) of a column ``p``: ``-sum p log p``; gradient ``-(log p + 1)``."""
    return -ca.sum1(casadi_xlogy(p, p))


def casadi_kl(p, q):
    """KL divergence (3.5) ``sum p log(p / q)``; gradients ``log(p/q) + 1`` and ``-p/q``."""
    return ca.sum1(casadi_xlogy(p, p) - casadi_xlogy(p, q))


def casadi_renyi(p, q, alpha):
    """Renyi divergence (3.3) ``log(sum p^alpha q^(1-alpha)) / (alpha - 1)``; KL for ``alpha == 1``.

    For ``|alpha - 1| < 0.1`` the sum is ``s + sum p expm1((alpha - 1) log(p/q))``
    with ``s = sum p`` (no cancellation as ``alpha -> 1`` when ``s = 1``); otherwise a log-sum-exp of
    ``alpha log p + (1 - alpha) log q`` over the support of ``p``, so tiny
    ``q`` cannot overflow ``q^(1 - alpha)``.
    """
    a = _alpha(alpha)
    if a == 1.0:
        return casadi_kl(p, q)
    d = a - 1.0
    if abs(d) < 0.1:
        # |d log(p/q)| <= 0.1 * 745 in double precision: expm1 cannot overflow
        excess = ca.if_else(p > 0, p * ca.expm1(d * (ca.log(p) - ca.log(q))), 0)
        mass = ca.sum1(p)
        return (ca.log(mass) + ca.log1p(ca.sum1(excess) / mass)) / d
    exponent = ca.if_else(p > 0, a * ca.log(p) + (1.0 - a) * ca.log(q), -np.inf)
    return ca.logsumexp(exponent) / d


def casadi_cauchy_schwarz(p, q):
    """Cauchy-Schwarz divergence (3.9) ``log(sum p^2) + log(sum q^2) - 2 log(sum p q)``."""
    return ca.log(ca.sumsqr(p)) + ca.log(ca.sumsqr(q)) - 2.0 * ca.log(ca.dot(p, q))


def casadi_expected_cmi(prior, likelihood):
    """Expected conditional mutual information (3.17)/(4.8) as an expression in ``prior``.

    Parameters
    ----------
    prior : casadi SX/MX/DM, shape (n_theta, 1)
    likelihood : array_like or casadi matrix, shape (n_theta, n_z)
        ``p(z | theta, e)``; a numpy table is validated.

    Returns
    -------
    casadi expression
        ``H(prior) + sum joint log joint - sum p_z log p_z`` (the same as
        ``H(prior) - sum_z p_z H(posterior_z)``). Its gradient in ``prior``
        is ``D_KL(p(z | theta, e) || p(z | e)) - 1`` for each theta.
    """
    if not isinstance(likelihood, (ca.SX, ca.MX, ca.DM)):
        likelihood = ca.DM(likelihood_table("likelihood", likelihood))
    n_z = likelihood.shape[1]
    joint = ca.repmat(prior, 1, n_z) * likelihood           # (n_theta, n_z)
    p_z = ca.sum1(joint).T                                 # (n_z, 1)
    return (casadi_entropy(prior) + ca.sum1(ca.sum2(casadi_xlogy(joint, joint)))
            - ca.sum1(casadi_xlogy(p_z, p_z)))


def casadi_gaussian_kl(mu0, S0, mu1, S1):
    """KL divergence (3.6) between Gaussians as a CasADi expression (small ``k``)."""
    k = mu0.shape[0]
    dmu = mu1 - mu0
    return 0.5 * (ca.trace(ca.solve(S1, S0)) + ca.dot(dmu, ca.solve(S1, dmu)) - k
                  + ca.log(ca.det(S1)) - ca.log(ca.det(S0)))


def expected_cmi_function(likelihood) -> ca.Function:
    """``V(prior) -> (V, dV/dprior)``: (4.8) and its AD gradient as a CasADi Function.

    Parameters
    ----------
    likelihood : array_like, shape (n_theta, n_z)
        ``p(z | theta, e)``.

    Returns
    -------
    casadi.Function
        Inputs ``prior`` (n_theta x 1); outputs ``V`` (1 x 1) and ``dV``
        (n_theta x 1).
    """
    L = likelihood_table("likelihood", likelihood)
    prior = ca.SX.sym("prior", L.shape[0])
    value = casadi_expected_cmi(prior, L)
    return ca.Function("expected_cmi", [prior], [value, ca.gradient(value, prior)],
                       ["prior"], ["V", "dV"])
