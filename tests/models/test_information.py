"""Information measures of Chapter 3: properties, closed forms vs integration, CasADi == numpy."""
import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, stats

from sensorplan.models import information as info
from sensorplan.models.errors import InputError

# derandomize: the default run is reproducible; explore with --hypothesis-seed=N
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True)


def pmf(n, allow_zero=True):
    low = 0.0 if allow_zero else 1e-3
    weights = st.lists(st.floats(low, 1.0), min_size=n, max_size=n).filter(lambda w: sum(w) > 1e-3)
    return weights.map(lambda w: np.asarray(w) / np.sum(w))


def pmf_pair(allow_zero=True):
    return st.integers(2, 6).flatmap(lambda n: st.tuples(pmf(n, allow_zero), pmf(n, allow_zero)))


def sensor_case():
    """(prior over theta, likelihood tables p(z | theta, e) for each e, p(e))."""
    def build(sizes):
        n_theta, n_z, n_e = sizes
        tables = st.lists(st.lists(pmf(n_z), min_size=n_theta, max_size=n_theta),
                          min_size=n_e, max_size=n_e)
        return st.tuples(pmf(n_theta), tables.map(np.asarray), pmf(n_e))
    return st.tuples(st.integers(2, 4), st.integers(2, 5), st.integers(1, 3)).flatmap(build)


# --------------------------------------------------------------------------
# discrete properties
# --------------------------------------------------------------------------
@SETTINGS
@given(pmf_pair())
def test_kl_is_nonnegative_satisfies_pinsker_and_vanishes_on_equal(pq):
    p, q = pq
    assert info.kl_divergence(p, p) == 0.0
    d = info.kl_divergence(p, q)
    # Pinsker: KL >= ||p - q||_1^2 / 2, so KL > 0 whenever p != q
    assert d >= 0.5 * np.sum(np.abs(p - q)) ** 2 - 1e-12


@SETTINGS
@given(pmf_pair(allow_zero=False), st.sampled_from([1e-3, 1e-5, 1e-7, 1e-9]))
def test_renyi_tends_to_kl_as_alpha_tends_to_one(pq, eps):
    p, q = pq
    kl = info.kl_divergence(p, q)
    for alpha in (1.0 - eps, 1.0 + eps):
        # |D_alpha - KL| = O(eps) with a constant bounded by the variance of log(p/q)
        r = np.log(p / q)
        bound = eps * (np.sum(p * r * r) + 1e-12) + 1e-13
        assert abs(info.renyi_divergence(p, q, alpha) - kl) <= bound


@SETTINGS
@given(pmf_pair(allow_zero=False))
def test_renyi_is_nonnegative_and_nondecreasing_in_alpha(pq):
    p, q = pq
    alphas = [0.1, 0.3, 0.5, 0.8, 0.95, 0.999, 1.0, 1.001, 1.05, 1.3, 2.0, 4.0]
    values = [info.renyi_divergence(p, q, a) for a in alphas]
    assert min(values) >= -1e-14
    scale = max(1.0, max(values))
    assert all(b >= a - 1e-11 * scale for a, b in zip(values, values[1:]))
    assert info.renyi_divergence(p, p, 0.5) == pytest.approx(0.0, abs=1e-15)


@SETTINGS
@given(pmf_pair())
def test_cauchy_schwarz_is_nonnegative_and_zero_only_on_equal(pq):
    p, q = pq
    assert info.cauchy_schwarz_divergence(p, p) == pytest.approx(0.0, abs=1e-14)
    d = info.cauchy_schwarz_divergence(p, q)
    assert d >= -1e-14
    # D_CS = -2 log cos(angle between p and q): zero iff p is parallel to q iff p == q
    cos = p @ q / np.sqrt((p @ p) * (q @ q))
    assert d == pytest.approx(-2.0 * np.log(cos), rel=1e-12, abs=1e-14)
    if np.max(np.abs(p - q)) > 1e-3:
        assert d > 0


@SETTINGS
@given(sensor_case())
def test_conditional_mutual_information_is_bounded_by_conditional_entropy(case):
    prior, tables, p_e = case
    joint = prior[:, None, None] * np.moveaxis(tables, 0, -1) * p_e[None, None, :]  # [theta, z, e]
    cmi = info.conditional_mutual_information(joint)
    h_theta_given_e = info.conditional_entropy(joint.sum(axis=1))
    assert 0.0 <= cmi <= h_theta_given_e + 1e-12
    # theta and e independent (2.2): H(theta | e) = H(theta) and I(theta; z | e) is the
    # p(e)-average of the per-condition expected CMI (3.17)
    assert h_theta_given_e == pytest.approx(info.entropy(prior), abs=1e-12)
    per_e = [info.expected_conditional_mutual_information(prior, t) for t in tables]
    assert cmi == pytest.approx(float(np.dot(p_e, per_e)), abs=1e-12)


@SETTINGS
@given(sensor_case())
def test_expected_measures_match_enumeration_over_measurements(case):
    prior, tables, _ = case
    L = tables[0]
    p_z = prior @ L
    terms = {"kl": 0.0, "renyi": 0.0, "cs": 0.0, "h": 0.0}
    for z in np.flatnonzero(p_z > 0):
        post = L[:, z] * prior / p_z[z]
        post = post / post.sum()
        terms["kl"] += p_z[z] * info.kl_divergence(post, prior)
        terms["renyi"] += p_z[z] * info.renyi_divergence(post, prior, 0.5)
        terms["cs"] += p_z[z] * info.cauchy_schwarz_divergence(post, prior)
        terms["h"] += p_z[z] * info.entropy(post)
    cmi = info.expected_conditional_mutual_information(prior, L)
    assert cmi == pytest.approx(info.entropy(prior) - terms["h"], abs=1e-12)
    assert info.expected_kl_divergence(prior, L) == pytest.approx(terms["kl"], abs=1e-12)
    assert info.expected_kl_divergence(prior, L) == pytest.approx(cmi, abs=1e-12)
    assert info.expected_renyi_divergence(prior, L, 0.5) == pytest.approx(terms["renyi"], abs=1e-12)
    assert info.expected_cauchy_schwarz_divergence(prior, L) == pytest.approx(terms["cs"], abs=1e-12)
    assert info.mutual_information(prior[:, None] * L) == pytest.approx(cmi, abs=1e-12)


def test_expected_information_of_useless_and_perfect_sensors():
    prior = np.array([0.3, 0.7])
    useless = np.array([[0.2, 0.5, 0.3], [0.2, 0.5, 0.3]])
    perfect = np.array([[1.0, 0.0], [0.0, 1.0]])
    for f in (info.expected_conditional_mutual_information, info.expected_kl_divergence,
              info.expected_cauchy_schwarz_divergence):
        assert f(prior, useless) == pytest.approx(0.0, abs=1e-15)
    assert info.expected_conditional_mutual_information(prior, perfect) == pytest.approx(info.entropy(prior))
    assert info.expected_kl_divergence(prior, perfect) == pytest.approx(info.entropy(prior))
    # the Renyi divergence of a point mass from the prior is -log prior(theta) for every alpha
    assert info.expected_renyi_divergence(prior, perfect, 3.0) == pytest.approx(info.entropy(prior))


def test_zero_log_zero_and_infinite_divergences():
    assert info.entropy([1.0, 0.0, 0.0]) == 0.0
    assert info.entropy([0.5, 0.5, 0.0]) == pytest.approx(np.log(2))
    assert info.kl_divergence([0.5, 0.5], [1.0, 0.0]) == np.inf
    assert info.kl_divergence([1.0, 0.0], [0.5, 0.5]) == pytest.approx(np.log(2))
    assert info.renyi_divergence([0.5, 0.5], [1.0, 0.0], 2.0) == np.inf
    assert info.renyi_divergence([0.5, 0.5], [1.0, 0.0], 0.5) == pytest.approx(np.log(2))
    assert info.renyi_divergence([1.0, 0.0], [0.0, 1.0], 0.5) == np.inf
    assert info.cauchy_schwarz_divergence([1.0, 0.0], [0.0, 1.0]) == np.inf


def test_extreme_probabilities_stay_finite_and_accurate():
    p = np.array([1.0 - 2e-300, 1e-300, 1e-300])
    q = np.array([1e-200, 0.5, 0.5 - 1e-200])
    assert info.kl_divergence(p, q) == pytest.approx(200 * np.log(10), rel=1e-12)
    assert info.renyi_divergence(p, q, 2.0) == pytest.approx(200 * np.log(10), rel=1e-12)
    assert np.isfinite(info.renyi_divergence(p, q, 1.0 + 1e-12))
    assert info.renyi_divergence(p, q, 1.0 + 1e-12) == pytest.approx(info.kl_divergence(p, q), rel=1e-9)
    # a subnormal q: p / q overflows, log p - log q does not
    tiny = 5e-324
    assert info.kl_divergence([1.0, 0.0], [tiny, 1.0]) == pytest.approx(-np.log(tiny), rel=1e-12)
    assert info.cauchy_schwarz_divergence([1.0, 0.0], [tiny, 1.0]) == pytest.approx(-2 * np.log(tiny), rel=1e-12)


def test_batches_along_leading_axes():
    rng = np.random.default_rng(0)
    P, Q = rng.dirichlet(np.ones(4), size=(3, 5)), rng.dirichlet(np.ones(4), size=(3, 5))
    for f in (info.kl_divergence, info.cauchy_schwarz_divergence,
              lambda p, q: info.renyi_divergence(p, q, 0.7)):
        batch = f(P, Q)
        assert batch.shape == (3, 5)
        assert batch[2, 1] == pytest.approx(f(P[2, 1], Q[2, 1]), rel=1e-13)
    L = rng.dirichlet(np.ones(3), size=4)
    V = info.expected_conditional_mutual_information(P, L)
    assert V.shape == (3, 5)
    assert V[1, 4] == pytest.approx(info.expected_conditional_mutual_information(P[1, 4], L), rel=1e-13)


@pytest.mark.parametrize("call, field", [
    (lambda: info.entropy([0.5, -0.1, 0.6]), "p"),
    (lambda: info.entropy([0.5, 0.6]), "p"),
    (lambda: info.entropy([]), "p"),
    (lambda: info.entropy([0.5, float("nan")]), "p"),
    (lambda: info.kl_divergence([0.5, 0.5], [0.2, 0.3, 0.5]), "q"),
    (lambda: info.kl_divergence([0.5, 0.5], [0.2, 0.3]), "q"),
    (lambda: info.renyi_divergence([0.5, 0.5], [0.5, 0.5], 0.0), "alpha"),
    (lambda: info.renyi_divergence([0.5, 0.5], [0.5, 0.5], "x"), "alpha"),
    (lambda: info.conditional_mutual_information(np.ones((2, 2)) / 4), "joint"),
    (lambda: info.expected_conditional_mutual_information([0.5, 0.5], [[0.5, 0.5]]), "prior"),
    (lambda: info.expected_conditional_mutual_information([0.5, 0.5], [[0.5, 0.6], [0.5, 0.5]]), "likelihood"),
    (lambda: info.gaussian_kl([0, 0], np.eye(2), [0], np.eye(1)), "mu1"),
    (lambda: info.gaussian_kl([0, 0], [[1, 2], [2, 1]], [0, 0], np.eye(2)), "S0"),
    (lambda: info.gaussian_entropy([[1, 0.5], [0.4, 1]]), "cov"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InputError) as err:
        call()
    assert err.value.field == field


# --------------------------------------------------------------------------
# Gaussian closed forms vs numerical integration and Monte Carlo
# --------------------------------------------------------------------------
GAUSS_1D = [((0.0, 1.0), (0.5, 2.0)), ((1.0, 0.3), (-0.5, 0.8)), ((0.0, 1.0), (0.0, 1.0))]


def _quad(f, lo=-30.0, hi=30.0):
    return integrate.quad(f, lo, hi, limit=400, epsabs=1e-13, epsrel=1e-11)[0]


@pytest.mark.parametrize("a, b", GAUSS_1D)
def test_gaussian_closed_forms_match_quadrature_in_1d(a, b):
    p, q = stats.norm(a[0], np.sqrt(a[1])), stats.norm(b[0], np.sqrt(b[1]))
    assert info.gaussian_entropy(a[1]) == pytest.approx(_quad(lambda x: -p.pdf(x) * p.logpdf(x)), abs=1e-9)
    kl = _quad(lambda x: p.pdf(x) * (p.logpdf(x) - q.logpdf(x)))
    assert info.gaussian_kl(a[0], a[1], b[0], b[1]) == pytest.approx(kl, abs=1e-9)
    for alpha in (0.3, 0.7, 1.0, 1.5):
        if alpha == 1.0:
            expected = kl
        else:
            s = _quad(lambda x: np.exp(alpha * p.logpdf(x) + (1 - alpha) * q.logpdf(x)))
            expected = np.log(s) / (alpha - 1)
        got = info.gaussian_renyi_divergence(a[0], a[1], b[0], b[1], alpha)
        assert got == pytest.approx(expected, abs=1e-9)
    cs = (np.log(_quad(lambda x: p.pdf(x) ** 2)) + np.log(_quad(lambda x: q.pdf(x) ** 2))
          - 2 * np.log(_quad(lambda x: p.pdf(x) * q.pdf(x))))
    assert info.gaussian_cauchy_schwarz_divergence(a[0], a[1], b[0], b[1]) == pytest.approx(cs, abs=1e-9)


def test_gaussian_renyi_is_infinite_where_the_integral_diverges():
    # alpha S1 + (1 - alpha) S0 = 2 * 0.1 - 1 < 0: p^2 / q grows like exp(+x^2)
    assert info.gaussian_renyi_divergence(0.0, 1.0, 0.0, 0.1, 2.0) == np.inf
    assert np.isfinite(info.gaussian_renyi_divergence(0.0, 0.1, 0.0, 1.0, 2.0))


def test_gaussian_renyi_tends_to_kl_without_cancellation():
    mu0, S0 = np.array([0.2, -0.1]), np.array([[1.0, 0.3], [0.3, 0.5]])
    mu1, S1 = np.array([0.0, 0.4]), np.array([[0.7, -0.1], [-0.1, 1.2]])
    kl = info.gaussian_kl(mu0, S0, mu1, S1)
    for eps in (1e-4, 1e-8, 1e-12):
        for alpha in (1 - eps, 1 + eps):
            assert info.gaussian_renyi_divergence(mu0, S0, mu1, S1, alpha) == pytest.approx(kl, rel=10 * eps + 1e-13)


def test_gaussian_closed_forms_match_monte_carlo_in_2d():
    rng = np.random.default_rng(7)
    mu0, S0 = np.array([0.2, -0.1]), np.array([[1.0, 0.3], [0.3, 0.5]])
    mu1, S1 = np.array([0.0, 0.4]), np.array([[0.7, -0.1], [-0.1, 1.2]])
    p, q = stats.multivariate_normal(mu0, S0), stats.multivariate_normal(mu1, S1)
    x = p.rvs(size=200_000, random_state=rng)
    lp, lq = p.logpdf(x), q.logpdf(x)

    def within(estimate_samples, value):
        se = np.std(estimate_samples) / np.sqrt(len(estimate_samples))
        return abs(np.mean(estimate_samples) - value) <= 5 * se

    assert within(-lp, info.gaussian_entropy(S0))
    assert within(lp - lq, info.gaussian_kl(mu0, S0, mu1, S1))
    alpha = 0.6  # E_p[(q/p)^(1 - alpha)] = exp((alpha - 1) D_alpha)
    assert within(np.exp((1 - alpha) * (lq - lp)),
                  np.exp((alpha - 1) * info.gaussian_renyi_divergence(mu0, S0, mu1, S1, alpha)))
    # int p q = E_p[q], int p^2 = E_p[p]; int q^2 in closed form 1 / sqrt(det(4 pi S1))
    pq, pp = np.exp(lq), np.exp(lp)
    qq = 1.0 / np.sqrt(np.linalg.det(4 * np.pi * S1))
    cs = info.gaussian_cauchy_schwarz_divergence(mu0, S0, mu1, S1)
    ratio = np.mean(pp) * qq / np.mean(pq) ** 2
    assert np.log(ratio) == pytest.approx(cs, abs=0.01)


# --------------------------------------------------------------------------
# CasADi versions equal the numpy ones
# --------------------------------------------------------------------------
@SETTINGS
@given(pmf_pair(), st.floats(0.2, 3.0))
def test_casadi_measures_equal_numpy(pq, alpha):
    p, q = pq
    P, Q = ca.DM(p), ca.DM(q)
    assert float(info.casadi_entropy(P)) == pytest.approx(info.entropy(p), rel=1e-12, abs=1e-14)
    kl = info.kl_divergence(p, q)
    if np.isfinite(kl):
        assert float(info.casadi_kl(P, Q)) == pytest.approx(kl, rel=1e-10, abs=1e-13)
    renyi = info.renyi_divergence(p, q, alpha)
    if np.isfinite(renyi) and np.all(q > 0):
        # casadi_renyi is the function of unnormalised p: log(sum p) / (alpha - 1) with
        # sum p = 1 +- 1 ulp costs up to 1e-15 / |alpha - 1| (alpha = 1 is the KL form)
        slack = 1e-12 + (1e-15 / abs(alpha - 1.0) if alpha != 1.0 else 0.0)
        assert float(info.casadi_renyi(P, Q, alpha)) == pytest.approx(renyi, rel=1e-9, abs=slack)
    cs = info.cauchy_schwarz_divergence(p, q)
    if np.isfinite(cs):
        assert float(info.casadi_cauchy_schwarz(P, Q)) == pytest.approx(cs, rel=1e-10, abs=1e-13)


@SETTINGS
@given(sensor_case())
def test_casadi_expected_cmi_equals_numpy(case):
    prior, tables, _ = case
    f = info.expected_cmi_function(tables[0])
    V, _ = f(prior)
    assert float(V) == pytest.approx(info.expected_conditional_mutual_information(prior, tables[0]),
                                     rel=1e-10, abs=1e-13)


def test_casadi_gaussian_kl_equals_numpy():
    mu0, S0 = np.array([0.2, -0.1]), np.array([[1.0, 0.3], [0.3, 0.5]])
    mu1, S1 = np.array([0.0, 0.4]), np.array([[0.7, -0.1], [-0.1, 1.2]])
    value = float(info.casadi_gaussian_kl(ca.DM(mu0), ca.DM(S0), ca.DM(mu1), ca.DM(S1)))
    assert value == pytest.approx(info.gaussian_kl(mu0, S0, mu1, S1), rel=1e-12)


def test_information_checks_pass_and_a_wrong_gradient_fails():
    from sensorplan.studies import verify
    from sensorplan.studies.checks import information as checks

    rng = np.random.default_rng(3)
    assert checks.entropy_gradient(rng).passed
    wrong = checks._gradient_check("wrong", rng, lambda r: (checks._interior_pmf(r, 3), None),
                                   lambda p, _: info.casadi_entropy(p), lambda p, _: -np.log(p))
    assert not wrong.passed
    assert "information.expected_cmi_gradient" in verify.builtin_checks()
