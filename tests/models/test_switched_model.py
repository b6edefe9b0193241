"""The switched LTI model (models/switched.py): python-control input and the CasADi dynamics."""
import control
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, chapter6_example


def test_from_state_space_equals_from_matrices():
    lq = chapter6_example(N=10)
    systems = [control.ss(A, B, np.eye(2), 0, dt=1.0) for A, B in zip(lq.A, lq.B)]
    built = SwitchedLQ.from_state_space(systems, lq.Q, lq.R, lq.Pf, lq.x0, lq.N)
    for name in ("A", "B", "Q", "R"):
        np.testing.assert_array_equal(np.array(getattr(built, name)), np.array(getattr(lq, name)))
    np.testing.assert_array_equal(built.Pf, lq.Pf)


def test_from_state_space_refuses_continuous_time():
    lq = chapter6_example(N=10)
    systems = [control.ss(lq.A[0], lq.B[0], np.eye(2), 0), control.ss(lq.A[1], lq.B[1], np.eye(2), 0)]
    with pytest.raises(InputError, match=r"systems\[1\]"):
        SwitchedLQ.from_state_space(systems, lq.Q, lq.R, lq.Pf, lq.x0, lq.N)


def test_dynamics_function_is_the_selected_mode_and_the_convex_combination():
    lq = chapter6_example(N=10)
    f = lq.dynamics_function()
    x, u = np.array([0.3, -0.7]), np.array([0.25])
    steps = [lq.A[i] @ x + lq.B[i] @ u for i in range(2)]
    for i in range(2):
        np.testing.assert_allclose(f(x, u, np.eye(2)[i]).full().ravel(), steps[i], rtol=1e-15)
    np.testing.assert_allclose(f(x, u, [0.25, 0.75]).full().ravel(), 0.25 * steps[0] + 0.75 * steps[1], rtol=1e-14)
