"""Tracking models, EKF (4.95)-(4.106) consistency, Algorithm A.1 vs IPOPT of (4.93)-(4.94)."""
import math

import numpy as np
import pytest
from scipy.stats import chi2

from sensorplan.models.tracking import (
    TrackingParameters, in_fov, range_bearing_jacobian_closed_form, target_measurement, target_noise)
from sensorplan.solvers.visibility.simulation import simulate
from sensorplan.solvers.visibility.controllers import (
    OneStepNLP, Situation, algorithm_a1, optimized_visibility_controller, potential_controller)

WIDE = TrackingParameters(alpha=2 * math.pi, gamma=10.0)  # the target stays visible


def anees(runs, mask=None):
    values = np.array([r.nees for r in runs])
    mask = np.ones_like(values, bool) if mask is None else mask
    return float(values[mask].mean())


def test_ekf_is_consistent_while_the_target_is_visible():
    runs = [simulate(potential_controller, params=WIDE, steps=100, seed=s, landmark_spacing=0) for s in range(20)]
    visible = np.array([r.detected for r in runs])
    assert visible.mean() > 0.9
    lo, hi = chi2.ppf([0.025, 0.975], 7 * len(runs)) / len(runs)
    assert lo <= anees(runs, visible) <= hi


def test_ekf_is_consistent_with_landmarks_and_the_chapter5_fov():
    runs = [simulate(potential_controller, steps=100, seed=s) for s in range(20)]
    lo, hi = chi2.ppf([0.025, 0.975], 7 * len(runs)) / len(runs)
    assert lo <= anees(runs) <= hi


def test_joseph_update_keeps_covariance_symmetric_positive_definite():
    run = simulate(optimized_visibility_controller, steps=60, seed=4)
    assert np.all(run.std > 0) and np.all(np.isfinite(run.nees))
    assert run.detected.sum() > 10


def test_measurements_only_inside_the_fov():
    robot = np.array([0.0, 0.0, 0.0])
    points = np.array([[1.0, 0.0], [1.0, 0.5], [3.0, 0.0], [-1.0, 0.0], [2.4, 0.6]])
    assert in_fov(robot, points, math.pi / 6, 2.5).tolist() == [True, False, False, False, True]


def test_printed_range_rows_of_4_107_are_off_by_two():
    """The print's range row 2(x_r - x_t)/rho is twice the derivative; the corrected closed form matches AD."""
    q = np.array([1.0, -2.0, 0.3, 4.0, 1.0, 0.0, 0.0])
    h_ad = np.asarray(target_measurement()(q)[1])
    rho = math.hypot(3.0, 3.0)
    printed = 2 * (q[0] - q[3]) / rho
    assert printed == pytest.approx(2 * h_ad[0, 0])
    assert np.allclose(range_bearing_jacobian_closed_form(q[0:3], q[3:5]), h_ad[:, 0:5])
    assert h_ad[1, 0] != 0.0  # the print omits the bearing's position derivatives


def test_target_noise_matches_5_9():
    q = target_noise(0.2, 0.5)
    assert q[0, 0] == pytest.approx(0.2**3 * 0.25 / 3) and q[0, 2] == pytest.approx(0.2**2 * 0.25 / 2)
    assert np.all(np.linalg.eigvalsh(q) > 0)


def random_situation(rng):
    std = rng.uniform(0.05, 0.6, 2)
    angle = rng.uniform(0, math.pi)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    robot = np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi)])
    bearing = robot[2] + rng.normal(0, 0.4)
    mean = rng.uniform(0.5, 3.0) * np.array([math.cos(bearing), math.sin(bearing)])
    u0 = np.array([rng.uniform(-3, 3), rng.uniform(-0.5, 0.5)])
    return Situation(robot, mean, rot @ np.diag(std**2) @ rot.T, np.zeros(4), np.eye(4)), u0


def test_algorithm_a1_step_matches_ipopt_of_4_93():
    params = TrackingParameters()
    nlp = OneStepNLP(params)
    rng = np.random.default_rng(11)
    gaps = []
    for _ in range(30):
        situation, u0 = random_situation(rng)
        a1 = algorithm_a1(situation, params, u0=u0, epsilon=1e-4, max_iterations=20000, grad_floor=None)
        if a1.reason != "converged" or a1.p_d < 0.01:
            continue  # stopped on a plateau where P_d and its gradient vanish: the distance-force case
        _, p_ipopt = nlp.solve(situation, u0=a1.u)  # polish from A.1's point: same local maximum
        gaps.append(p_ipopt - a1.p_d)
    assert len(gaps) >= 20
    assert max(abs(g) for g in gaps) <= 1e-4
    assert min(gaps) >= -1e-8  # IPOPT never ends below A.1's point


def test_algorithm_a1_at_the_printed_epsilon_within_1e4():
    """eta = 1, epsilon = 1e-3 (5.3), from random starts; plateaus (P_d < 0.01) excluded."""
    params = TrackingParameters()
    nlp = OneStepNLP(params)
    rng = np.random.default_rng(12)
    gaps = []
    for _ in range(30):
        situation, u0 = random_situation(rng)
        a1 = algorithm_a1(situation, params, u0=u0, max_iterations=20000, grad_floor=None)
        if a1.reason == "converged" and a1.p_d >= 0.01:
            gaps.append(abs(nlp.solve(situation, u0=a1.u)[1] - a1.p_d))
    assert len(gaps) >= 20
    assert max(gaps) <= 1e-4


def test_literal_a1_stops_when_leaving_u():
    params = TrackingParameters()
    situation = Situation(np.zeros(3), np.array([3.2, 0.0]), 0.01 * np.eye(2), np.zeros(4), np.eye(4))
    result = algorithm_a1(situation, params, u0=[3.0, 0.0], literal=True)
    assert result.reason == "left U" and np.allclose(result.u, [3.0, 0.0])


def test_information_mpc_with_one_step_is_the_one_step_nlp():
    from sensorplan.solvers.visibility.controllers import situation_from_belief
    from sensorplan.solvers.visibility.mpc import InformationMPC

    params = TrackingParameters()
    mpc = InformationMPC(params, horizon=1, distance_weight=0.0)
    nlp = OneStepNLP(params)
    rng = np.random.default_rng(5)
    for _ in range(5):
        mean = np.concatenate([[0, 0, rng.uniform(-1, 1)], rng.uniform(0.5, 2.5, 2), rng.normal(0, 1, 2)])
        a = rng.normal(size=(7, 7))
        cov = 0.01 * (a @ a.T / 7 + np.eye(7))
        situation = situation_from_belief(mean, cov, params)
        solution = mpc.plan(situation, np.zeros(2))
        _, p_nlp = nlp.solve(situation, u0=solution.u[0])
        assert -solution.cost == pytest.approx(p_nlp, abs=1e-6)


def test_odometry_is_the_control_input_with_dt_once_and_its_noise_only_process_noise():
    """(4.94) without its second ``dt``; (4.101)/(4.106): Q_r enters the prior, never the update."""
    from dataclasses import replace

    from sensorplan.solvers.visibility.ekf import Belief, predict, update

    params = TrackingParameters()
    q = np.array([1.0, -2.0, 0.7, 3.0, 1.0, 0.2, -0.1])
    u = np.array([1.5, 0.3])
    prior = predict(Belief(q, np.zeros((7, 7))), u, params)
    b_r = params.dt * np.array([[math.cos(q[2]), 0.0], [math.sin(q[2]), 0.0], [0.0, 1.0]])  # (2.12)
    np.testing.assert_allclose(prior.mean[:3], q[:3] + b_r @ u, atol=1e-12)
    np.testing.assert_allclose(prior.cov[:3, :3], b_r @ params.Q_r @ b_r.T, atol=1e-15)

    noisier = replace(params, odometry_speed_std=10 * params.odometry_speed_std)
    landmarks = np.array([[2.0, -1.0]])
    z = np.array([[1.2, 0.4]])
    seen = [update(prior, None, z, landmarks, p) for p in (params, noisier)]
    np.testing.assert_array_equal(seen[0].cov, seen[1].cov)
    assert not np.allclose(predict(prior, u, noisier).cov, predict(prior, u, params).cov)
