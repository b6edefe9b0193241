"""The one angle wrap: numeric and symbolic forms agree, land in [-pi, pi] and keep small angles exact."""
import math

import casadi as ca
import numpy as np

from sensorplan.models.angles import wrap_angle


def test_wrap_lands_in_one_turn_and_differs_by_whole_turns():
    angles = np.random.default_rng(0).uniform(-50, 50, 2000)
    wrapped = wrap_angle(angles)
    assert np.all(np.abs(wrapped) <= math.pi)
    turns = (angles - wrapped) / (2 * math.pi)
    assert np.allclose(turns, np.round(turns), atol=1e-12)
    assert abs(float(wrap_angle(-math.pi))) == math.pi  # at the cut either sign may come out


def test_small_angles_are_returned_exactly():
    for value in (0.0, 1e-300, -1e-17, 1e-9, -0.25):
        assert float(wrap_angle(value)) == value


def test_symbolic_wrap_matches_numeric_and_is_smooth():
    x = ca.SX.sym("x")
    f = ca.Function("wrap", [x], [wrap_angle(x), ca.jacobian(wrap_angle(x), x)])
    for value in (-7.0, -3.0, 0.1, 2.5, 9.0):
        wrapped, slope = f(value)
        assert abs(float(wrapped) - float(wrap_angle(value))) <= 1e-15
        assert abs(float(slope) - 1.0) <= 1e-12


def test_numeric_wrap_equals_the_complex_exponential_form():
    angles = np.random.default_rng(1).uniform(-20, 20, 1000)
    assert np.array_equal(wrap_angle(angles), np.angle(np.exp(1j * angles)))
