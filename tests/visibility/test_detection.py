"""P_d (4.90)-(4.91): quadrature accuracy, range, input checking, gradient checks."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import integrate

from sensorplan.models.detection import (
    detection_function, detection_probability, detection_probability_gradient,
    detection_probability_hessian, required_panels)
from sensorplan.models.errors import InputError


def scipy_reference(pose, mean, cov, alpha, gamma):
    """Nested adaptive quadrature in polar coordinates about the apex (independent of the model)."""
    info = np.linalg.inv(cov)
    norm = 1.0 / (2.0 * math.pi * math.sqrt(np.linalg.det(cov)))
    apex = pose[:2]

    def radial(phi):
        d = np.array([math.cos(pose[2] + phi), math.sin(pose[2] + phi)])
        peak = d @ info @ (mean - apex) / (d @ info @ d)
        ex, ey = apex - mean
        a, b, c = info[0, 0], info[0, 1], info[1, 1]

        def f(r):
            u, v = ex + r * d[0], ey + r * d[1]
            return r * math.exp(-0.5 * (a * u * u + 2 * b * u * v + c * v * v))

        return integrate.quad(f, 0.0, gamma, points=[peak] if 0 < peak < gamma else None,
                              epsabs=1e-11, epsrel=1e-10, limit=200)[0]

    bearing = math.remainder(math.atan2(mean[1] - apex[1], mean[0] - apex[0]) - pose[2], 2 * math.pi)
    points = [bearing] if abs(bearing) < alpha / 2 else None
    return norm * integrate.quad(radial, -alpha / 2, alpha / 2, points=points,
                                 epsabs=1e-10, epsrel=1e-10, limit=200)[0]


def random_situation(rng):
    gamma = rng.uniform(0.5, 5.0)
    alpha = rng.uniform(0.1, 2 * math.pi)
    std = np.exp(rng.uniform(math.log(0.05), math.log(3.0), 2))
    angle = rng.uniform(0.0, math.pi)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    cov = rot @ np.diag(std**2) @ rot.T
    mean = rng.uniform(-3.0, 3.0, 2)
    pose = np.array([*(mean + rng.normal(0.0, 0.6 * gamma, 2)), rng.uniform(-math.pi, math.pi)])
    return pose, mean, cov, alpha, gamma


def test_matches_scipy_adaptive_quadrature_to_1e6():
    rng = np.random.default_rng(20140101)
    errors, values = [], []
    for _ in range(50):
        situation = random_situation(rng)
        values.append(scipy_reference(*situation))
        errors.append(abs(detection_probability(*situation) - values[-1]))
    assert max(errors) <= 1e-6
    # the sample is not degenerate: many situations with P_d well inside (0, 1)
    assert sum(0.05 < v < 0.95 for v in values) >= 15


def test_default_order_is_accurate_in_the_chapter5_regime():
    """Default 4 x 20 nodes (used inside the controllers) on the 5.3 FOV, sigma down to 3 cm."""
    rng = np.random.default_rng(3)
    f = detection_function()
    for _ in range(15):
        std = rng.uniform(0.03, 1.0, 2)
        cov = np.diag(std**2)
        mean = rng.uniform(-1, 1, 2)
        pose = np.array([*(mean - [rng.uniform(0.2, 2.8), rng.normal(0, 0.3)]), rng.normal(0, 0.4)])
        assert required_panels(pose, mean, cov, math.pi / 6, 2.5) == 4
        value = float(f(pose, mean, cov, math.pi / 6, 2.5)[0])
        assert abs(value - scipy_reference(pose, mean, cov, math.pi / 6, 2.5)) <= 1e-6


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-10, 10), y=st.floats(-10, 10), theta=st.floats(-10, 10),
       sx=st.floats(0.2, 5), sy=st.floats(0.2, 5), rho=st.floats(-0.95, 0.95),
       alpha=st.floats(1e-3, 2 * math.pi), gamma=st.floats(0.1, 10))
def test_unclipped_quadrature_lies_in_unit_interval(x, y, theta, sx, sy, rho, alpha, gamma):
    cov = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
    pose, mean = np.array([x, y, theta]), np.zeros(2)
    panels = required_panels(pose, mean, cov, alpha, gamma)
    raw = float(detection_function(20, panels)(pose, mean, cov, alpha, gamma)[0])
    assert -1e-9 <= raw <= 1.0 + 1e-9


def test_full_disc_of_isotropic_target_at_apex_is_rayleigh():
    # P(|x| <= gamma) for N(0, s^2 I) is 1 - exp(-gamma^2 / (2 s^2))
    value = detection_probability([0, 0, 0.3], [0, 0], 0.49 * np.eye(2), 2 * math.pi, 1.1)
    assert value == pytest.approx(1 - math.exp(-1.1**2 / (2 * 0.49)), abs=1e-12)


def test_hessian_matches_differences_of_gradient():
    rng = np.random.default_rng(8)
    for _ in range(5):
        pose, mean, cov, alpha, gamma = random_situation(rng)
        hess = detection_probability_hessian(pose, mean, cov, alpha, gamma)
        h = 1e-5
        fd = np.column_stack([
            (detection_probability_gradient(pose + h * e, mean, cov, alpha, gamma)
             - detection_probability_gradient(pose - h * e, mean, cov, alpha, gamma)) / (2 * h)
            for e in np.eye(3)])
        assert np.allclose(hess, fd, atol=1e-6)
        assert np.allclose(hess, hess.T, atol=1e-10)


@pytest.mark.parametrize("field, kwargs", [
    ("cov", dict(cov=[[1, 0.5], [0.4, 1]])),
    ("cov", dict(cov=[[1, 0], [0, -1]])),
    ("alpha", dict(alpha=0.0)),
    ("alpha", dict(alpha=7.0)),
    ("gamma", dict(gamma=-1.0)),
    ("pose", dict(pose=[0, 0])),
    ("mean", dict(mean=[0, float("nan")])),
])
def test_bad_input_names_the_field(field, kwargs):
    args = dict(pose=[0, 0, 0], mean=[1, 0], cov=np.eye(2), alpha=1.0, gamma=2.0)
    args.update(kwargs)
    with pytest.raises(InputError) as info:
        detection_probability(**args)
    assert info.value.field == field


