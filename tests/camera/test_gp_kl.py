"""GP velocity model (3.30)-(3.31) and the closed-form expected KL h_i (4.53)-(4.58)."""
import numpy as np
import pytest
from scipy.stats import multivariate_normal

from sensorplan.models.errors import InputError
from sensorplan.models.expected_kl import expected_kl, expected_kl_naive, precompute
from sensorplan.models.gp import fit_gp, se_kernel


def _data(rng, n):
    p = rng.uniform(0, 10, size=(n, 2))
    v = np.column_stack([np.sin(p[:, 1] / 3), np.cos(p[:, 0] / 3)]) + 0.1 * rng.normal(size=(n, 2))
    return p, v, rng.uniform(0.01, 0.1, size=n)


def test_gp_matches_dense_formulas():
    rng = np.random.default_rng(0)
    p, v, s2 = _data(rng, 25)
    gp = fit_gp(p, v, s2, length_scale=2.0)
    x = rng.uniform(0, 10, size=(7, 2))
    a_inv = np.linalg.inv(se_kernel(p, p, 2.0) + np.diag(s2))
    kxp = se_kernel(x, p, 2.0)
    mean, var = gp.predict(x)
    np.testing.assert_allclose(mean, kxp @ a_inv @ v, atol=1e-10)  # (3.30)
    np.testing.assert_allclose(var, 1 - np.einsum("ij,jk,ik->i", kxp, a_inv, kxp), atol=1e-10)  # (3.31)
    cov = se_kernel(p, p, 2.0) + np.diag(s2)
    ref = sum(multivariate_normal(np.zeros(25), cov).logpdf(v[:, c]) for c in range(2))
    assert abs(gp.log_marginal_likelihood() - ref) < 1e-8


def _dense_posterior(p, v, s2, x, ell):
    """Posterior of f(X) over both outputs as a 2L-vector (x-outputs then y-outputs)."""
    a_inv = np.linalg.inv(se_kernel(p, p, ell) + np.diag(s2))
    kxp = se_kernel(x, p, ell)
    mean = kxp @ a_inv @ v  # (L, 2)
    cov = se_kernel(x, x, ell) - kxp @ a_inv @ kxp.T
    return mean.T.ravel(), np.kron(np.eye(2), cov)


def _gauss_kl(m0, s0, m1, s1):
    """KL(N(m0, s0) || N(m1, s1)), dense."""
    s1_inv = np.linalg.inv(s1)
    d = m1 - m0
    return 0.5 * (np.trace(s1_inv @ s0) + d @ s1_inv @ d - len(m0)
                  + np.linalg.slogdet(s1)[1] - np.linalg.slogdet(s0)[1])


def _direct_h(p, v, s2, x_int, y, noise, ell, measurement, order=4):
    """E_z KL(post(k+1) || post(k)) with both posteriors built densely, z by Gauss-Hermite."""
    m1, c1 = _dense_posterior(p, v, s2, x_int, ell)
    gp = fit_gp(p, v, s2, ell)
    mu, var = gp.predict(y[None, :])
    sd = np.sqrt(var[0] + noise) if measurement == "predictive" else np.sqrt(noise)
    nodes, weights = np.polynomial.hermite_e.hermegauss(order)
    weights = weights / weights.sum()
    total = 0.0
    for zx, wx in zip(nodes, weights):
        for zy, wy in zip(nodes, weights):
            z = mu[0] + sd * np.array([zx, zy])
            m2, c2 = _dense_posterior(np.vstack([p, y]), np.vstack([v, z]), np.append(s2, noise), x_int, ell)
            total += wx * wy * _gauss_kl(m2, c2, m1, c1)
    return total


@pytest.mark.parametrize("measurement", ["predictive", "print"])
def test_closed_form_equals_direct_kl(measurement):
    rng = np.random.default_rng(1)
    for trial in range(6):
        p, v, s2 = _data(rng, int(rng.integers(0, 8)) + 1)
        x_int = rng.uniform(0, 10, size=(int(rng.integers(1, 6)), 2))
        ell, noise = rng.uniform(1.5, 4), rng.uniform(0.02, 0.3)
        pre = precompute(fit_gp(p, v, s2, ell), x_int)
        ys = rng.uniform(0, 10, size=(3, 2))
        h = expected_kl(pre, ys, noise, measurement=measurement)
        for y, hy in zip(ys, h):
            ref = _direct_h(p, v, s2, x_int, y, noise, ell, measurement)
            assert abs(hy - ref) <= 1e-7 * max(1.0, abs(ref)), (trial, hy, ref)
            assert hy >= 0


def test_position_noise_average_equals_direct():
    rng = np.random.default_rng(2)
    p, v, s2 = _data(rng, 6)
    x_int = rng.uniform(0, 10, size=(4, 2))
    pre = precompute(fit_gp(p, v, s2, 2.5), x_int)
    x = np.array([4.0, 5.0])
    h = expected_kl(pre, x[None, :], 0.05, position_var=0.3, order=3)[0]
    nodes, w = np.polynomial.hermite_e.hermegauss(3)
    w = w / w.sum()
    ref = sum(wa * wb * _direct_h(p, v, s2, x_int, x + np.sqrt(0.3) * np.array([a, b]), 0.05, 2.5, "predictive")
              for a, wa in zip(nodes, w) for b, wb in zip(nodes, w))
    assert abs(h - ref) < 1e-7


@pytest.mark.parametrize("measurement", ["predictive", "print"])
def test_fast_equals_naive(measurement):
    rng = np.random.default_rng(3)
    p, v, s2 = _data(rng, 60)
    x_int = np.array([[i, j] for i in range(1, 10, 3) for j in range(1, 10, 3)], float)
    gp = fit_gp(p, v, s2, 2.0)
    pre = precompute(gp, x_int)
    ys = rng.uniform(0, 10, size=(20, 2))
    fast = expected_kl(pre, ys, 0.05, measurement=measurement)
    naive = [expected_kl_naive(gp, x_int, y, 0.05, measurement=measurement) for y in ys]
    np.testing.assert_allclose(fast, naive, rtol=0, atol=1e-9)


def test_empty_gp_and_bad_input():
    pre = precompute(fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 0.1, 2.0), [[0.0, 0.0]])
    # No data: rho = k(X, y)^2, Q = 1 + s^2.
    h = expected_kl(pre, [[0.0, 0.0]], 0.1)[0]
    assert abs(h - (-np.log1p(-1 / 1.1))) < 1e-12
    with pytest.raises(InputError, match="noise_var"):
        expected_kl(pre, [[0.0, 0.0]], 0.0)
    with pytest.raises(InputError, match="length_scale"):
        fit_gp([[0, 0]], [[1, 1]], 0.1, -1.0)


def test_lower_solve_is_solve_triangular_bit_for_bit():
    """The direct LAPACK call equals scipy's solve_triangular(lower=True) for C and F factors, 1-D and 2-D sides."""
    from scipy.linalg import solve_triangular

    from sensorplan.models.gp import lower_solve

    rng = np.random.default_rng(4)
    for n, m in ((1, 1), (6, 3), (120, 50), (40, 200)):
        a = rng.standard_normal((n, n))
        chol = np.linalg.cholesky(a @ a.T + n * np.eye(n))
        for factor in (chol, np.asfortranarray(chol)):
            for rhs in (rng.standard_normal((n, m)), rng.standard_normal((m, n)).T, rng.standard_normal(n)):
                assert np.array_equal(lower_solve(factor, rhs), solve_triangular(factor, rhs, lower=True))
    assert lower_solve(np.eye(3), np.zeros((3, 0))).shape == (3, 0)
