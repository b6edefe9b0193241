"""The unicycle models: closed-form Jacobians == AD == finite differences, RK4 accuracy."""
import numpy as np
import pytest
import scipy.integrate

from sensorplan.models import unicycle
from sensorplan.models.errors import InputError
from sensorplan.studies.verify import run_checks


@pytest.mark.parametrize("name", ["unicycle.discrete_jacobians", "unicycle.ode_jacobians"])
def test_closed_form_jacobians_match_ad_and_finite_differences(name):
    (result,) = run_checks([name], seed=3)
    assert result.passed and result.n_points == 800
    assert result.max_rel_err < 1e-7


def test_closed_form_equals_ad_to_rounding():
    rng = np.random.default_rng(0)
    jac = unicycle.discrete_jacobians()
    for _ in range(50):
        q, u, dt = rng.normal(size=3) * 5, rng.normal(size=2), rng.uniform(0.01, 1)
        phi, b = unicycle.discrete_jacobians_closed_form(q, u, dt)
        phi_ad, b_ad = jac(q, u, dt)
        np.testing.assert_allclose(phi, phi_ad, atol=1e-14)
        np.testing.assert_allclose(b, b_ad, atol=1e-14)


def test_discrete_step_is_2_11():
    q, u, dt = np.array([1.0, 2.0, 0.3]), np.array([1.5, -0.2]), 0.1
    expected = q + np.array([[np.cos(0.3) * dt, 0], [np.sin(0.3) * dt, 0], [0, dt]]) @ u
    np.testing.assert_allclose(np.asarray(unicycle.discrete()(q, u, dt)).ravel(), expected, rtol=1e-15)


def test_rk4_step_converges_to_the_ode_at_fourth_order():
    x0, u = np.array([0.0, 0.0, 0.2, 1.0]), np.array([0.5, 0.1])
    exact = scipy.integrate.solve_ivp(lambda t, x: np.asarray(unicycle.ode()(x, u)).ravel(), (0, 1.0), x0,
                                      rtol=1e-12, atol=1e-12).y[:, -1]
    errors = [np.linalg.norm(np.asarray(unicycle.rk4_step(m)(x0, u, 1.0)).ravel() - exact) for m in (2, 4)]
    assert errors[1] < 1e-5 and 12 < errors[0] / errors[1] < 20  # 2^4 = 16


def test_functions_have_named_inputs_and_outputs():
    f = unicycle.ode()
    assert f.name_in() == ["x", "u"] and f.name_out() == ["xdot"]
    assert unicycle.discrete_jacobians().name_out() == ["Phi_r", "B_r"]
    assert unicycle.rk4_step(3).name_in() == ["x0", "u", "dt"]


def test_bounds_of_section_5_1_and_their_validation():
    assert (unicycle.A_MAX, unicycle.V_MAX, unicycle.W_MAX) == (5.0, 2.0, np.pi / 10)
    with pytest.raises(InputError, match="bounds.v_max"):
        unicycle.Bounds(v_max=-1.0)
    with pytest.raises(InputError, match="bounds.a_max"):
        unicycle.Bounds(a_max=float("nan"))
    assert unicycle.Bounds.none() == unicycle.Bounds(np.inf, np.inf, np.inf)
    with pytest.raises(InputError, match="substeps"):
        unicycle.rk4_step(0)
