"""SIR particle filter (4.44)-(4.52), Monte Carlo EKL (4.60)-(4.61), study mc-variance."""
import numpy as np
import pandas as pd
from scipy.integrate import trapezoid

from sensorplan.models.expected_kl import expected_kl, precompute
from sensorplan.models.gp import fit_gp
from sensorplan.solvers.camera.particle_filter import (
    ParticleSet,
    in_rectangle,
    initial_particles,
    mc_expected_kl,
    particle_information,
    particle_information_levels,
    predict,
    update_not_seen,
    update_seen,
)
from sensorplan.studies.catalog.mc_variance import STUDY


def _uniform_flow_gp():
    p = np.array([[x, y] for x in range(0, 21, 2) for y in range(0, 21, 2)], float)
    return fit_gp(p, np.tile([1.0, 0.0], (len(p), 1)), 1e-4, 3.0)


def test_predict_moves_with_the_field_and_resets_weights():
    rng = np.random.default_rng(0)
    ps = initial_particles([5.0, 5.0], 0.01, [0.7, 0.3], 2000, rng)
    gp = _uniform_flow_gp()
    zero = fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 0.1, 3.0)  # GP_0: mean 0, unit variance
    out = predict(ps, [gp, zero], 2.0, rng)
    np.testing.assert_allclose(out.positions[0].mean(axis=0), [7.0, 5.0], atol=0.02)
    np.testing.assert_allclose(out.positions[1].mean(axis=0), [5.0, 5.0], atol=0.15)
    assert abs(out.positions[1, :, 0].std() - 2.0) < 0.1  # sqrt(0.01 + var dt^2) with var ~ 1
    np.testing.assert_allclose(out.weights, np.repeat([[0.7 / 2000], [0.3 / 2000]], 2000, axis=1))


def test_updates():
    rng = np.random.default_rng(1)
    ps = initial_particles([5.0, 5.0], 4.0, [0.5, 0.5], 3000, rng)
    rect = (4.0, 4.0, 2.0, 2.0)
    unseen = update_not_seen(ps, rect)
    assert np.all(unseen.weights[in_rectangle(ps.positions, rect)] == 0)
    assert abs(unseen.weights.sum() - 1) < 1e-12
    seen = update_seen(ps, [6.0, 3.0], 0.04, field_probabilities=[0.9, 0.1])
    np.testing.assert_allclose(seen.field_probabilities, [0.9, 0.1])
    np.testing.assert_allclose(seen.mean(), [6.0, 3.0], atol=0.05)


def test_mc_ekl_is_unbiased():
    """Mean of (4.61) over repeats equals the integral (4.59) over a fine grid."""
    rng = np.random.default_rng(2)
    p = rng.uniform(0, 10, size=(15, 2))
    pre = precompute(fit_gp(p, np.ones((15, 2)), 0.01, 2.5), [[3.0, 3.0], [6.0, 6.0], [8.0, 2.0]])
    rect, mean, sd = (3.0, 3.0, 4.0, 4.0), np.array([5.0, 4.0]), 1.5
    g = np.linspace(3.0, 7.0, 201)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    dens = np.exp(-np.sum((grid - mean) ** 2, axis=1) / (2 * sd**2)) / (2 * np.pi * sd**2)
    integrand = (expected_kl(pre, grid, 0.05) * dens).reshape(201, 201)
    exact = trapezoid(trapezoid(integrand, g, axis=1), g)
    est = []
    for _ in range(150):
        ps = ParticleSet(mean + sd * rng.standard_normal((1, 500, 2)), np.full((1, 500), 1 / 500))
        est.append(mc_expected_kl([ps], [pre], rect, 0.05))
    assert abs(np.mean(est) - exact) < 4 * np.std(est) / np.sqrt(len(est))


def test_mc_variance_quick_grid_and_claim():
    rows = []
    for s in STUDY.quick_grid["particles"]:
        for rep in range(STUDY.quick_replicates):
            point = {"particles": s, "repeats": STUDY.quick_grid["repeats"][0]}
            rows.append({**point, **STUDY.run(point, 100 * s + rep)})
    df = pd.DataFrame(rows)
    assert STUDY.run({"particles": 10, "repeats": 5}, 7) == STUDY.run({"particles": 10, "repeats": 5}, 7)
    (result,) = STUDY.claims[0].evaluate(df)
    assert -1.4 < result.value < -0.6 and result.ci95[0] <= result.value <= result.ci95[1]
    inside = -1.1 < result.ci95[0] and result.ci95[1] < -0.9
    assert (result.verdict == "reproduced") == inside


def test_information_of_all_zoom_levels_equals_one_level_at_a_time():
    """One rho (4.57) pass for every sigma_v^2 gives each level's weights (4.86) bit for bit, GP_0 included."""
    rng = np.random.default_rng(4)
    interest = rng.uniform(0, 20, (25, 2))
    gps = [_uniform_flow_gp(), fit_gp(np.zeros((0, 2)), np.zeros((0, 2)), 0.1, 3.0)]
    pres = [precompute(gp, interest) for gp in gps]
    ps = ParticleSet(rng.uniform(0, 20, (2, 30, 2)), rng.dirichlet(np.ones(60)).reshape(2, 30))
    noise = [0.05, 0.3]
    levels = particle_information_levels(ps, pres, noise)
    assert levels.shape == (2, 2, 30)
    for level, nv in enumerate(noise):
        assert np.array_equal(levels[level], particle_information(ps, pres, nv))
