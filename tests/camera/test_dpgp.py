"""DP-GP Gibbs sampler (3.20) and association probabilities (3.34)-(3.35)."""
import numpy as np
from scipy.optimize import linear_sum_assignment

from sensorplan.models.velocity_fields import N_FIELDS, ZOOM_LEVELS, measure, simulate_trajectory, velocity
from sensorplan.solvers.camera.dpgp import GibbsSettings, TrackData, association_probabilities, fit_dpgp


def _track(field, rng, zoom=ZOOM_LEVELS[0]):
    traj = simulate_trajectory(field, rng, dt=1.0, max_steps=25)
    rect = (-1.0, -1.0, 22.0, 22.0)
    ms = [measure(x, v, rect, zoom, rng) for x, v in zip(traj.positions, traj.velocities)]
    y = np.array([m[0] for m in ms]); z = np.array([m[1] for m in ms])
    return TrackData(y, z, np.full(len(ms), zoom.sigma_v**2))


def _accuracy(labels, truth):
    k = max(labels.max(), truth.max()) + 1
    table = np.zeros((k, k))
    for a, b in zip(labels, truth):
        table[a, b] += 1
    r, c = linear_sum_assignment(-table)
    return table[r, c].sum() / len(truth)


def test_fields_are_distinct_and_smooth():
    g = np.random.default_rng(0).uniform(0, 20, size=(200, 2))
    vs = [velocity(i, g) for i in range(N_FIELDS)]
    for i in range(N_FIELDS):
        for j in range(i):
            assert np.sqrt(np.mean(np.sum((vs[i] - vs[j]) ** 2, axis=1))) > 0.8
    np.testing.assert_allclose(velocity(2, [[10.0, 10.0]]), [[0.0, 0.0]])


def test_zoom_noise_is_positive_and_grows_with_the_fov():
    """(2.5) prints zero covariances: both noises are positive and smaller at the narrow zoom."""
    narrow, wide = ZOOM_LEVELS
    assert 0 < narrow.sigma_x < wide.sigma_x and 0 < narrow.sigma_v < wide.sigma_v and narrow.lx < wide.lx


def test_gibbs_recovers_four_fields():
    rng = np.random.default_rng(5)
    truth = np.repeat(np.arange(N_FIELDS), 5)
    tracks = [_track(int(f), rng) for f in truth]
    model = fit_dpgp(tracks, rng, GibbsSettings())  # burn-in 200, 40 samples, thinning 5
    acc = _accuracy(model.assignments, truth)
    assert acc >= 0.9, (acc, model.assignments)
    assert len(model.fields) == N_FIELDS
    # (3.34): a fresh track of field 3 is associated with the right field.
    w = association_probabilities(model, _track(2, rng))
    field_of_truth = np.bincount(model.assignments[truth == 2]).argmax()
    assert w.argmax() == field_of_truth and abs(w.sum() - 1) < 1e-12
