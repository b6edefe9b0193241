"""DP-GP Gibbs sampler (3.20) and association probabilities (3.34)-(3.35)."""
import numpy as np
from scipy.optimize import linear_sum_assignment

from sensorplan.models.velocity_fields import N_FIELDS, ZOOM_LEVELS, measure, simulate_trajectory, velocity
from sensorplan.solvers.camera import dpgp
from sensorplan.solvers.camera.dpgp import (GibbsData, GibbsSettings, TrackData, association_probabilities, fit_dpgp,
                                            sample_assignments)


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


def _gibbs_data(seed, per_field=6):
    rng = np.random.default_rng(seed)
    tracks = [_track(int(f), rng).thinned(8) for f in np.repeat(np.arange(N_FIELDS), per_field)]
    return GibbsData(tracks, GibbsSettings().length_scale)


class _CompiledCluster:
    """The compiled chain's field state (``_single``/``_joined``/``_without``) behind the reference's interface."""

    def __init__(self, members, data, state):
        self.members, self.data = members, data
        self.starts = np.array([0] + [sl.stop for sl in data.slices], np.int64)
        self.rows, self.chol, self.proj, self.white_v = state

    @classmethod
    def single(cls, j, data):
        starts = np.array([0] + [sl.stop for sl in data.slices], np.int64)
        return cls([j], data, dpgp._single(j, data.kernel, data.velocities, data.noise_var, starts))

    def log_predictive(self, j):
        d = self.data
        row = dpgp._log_predictive_row(np.array(self.members), self.chol, self.proj, self.white_v, d.kernel,
                                       d.velocities, d.noise_var, self.starts)
        return row[j]

    def joined(self, j):
        d = self.data
        return _CompiledCluster(self.members + [j], d, dpgp._joined(self.rows, self.chol, self.proj, self.white_v, j,
                                                                    d.kernel, d.velocities, d.noise_var, self.starts))

    def without(self, j):
        d, position = self.data, self.members.index(j)
        a = int(sum(d.rows[m].size for m in self.members[:position]))
        b = a + d.rows[j].size
        state = dpgp._without(self.rows, self.chol, self.proj, self.white_v, a, b, d.kernel, d.velocities, d.noise_var)
        return _CompiledCluster(self.members[:position] + self.members[position + 1:], d, state)


def test_block_updated_clusters_match_refactoring(reference_dpgp):
    """The compiled chain's bordered / cut factors and predictive densities equal a refactoring from the data."""
    data = _gibbs_data(1)
    fast, slow = _CompiledCluster.single(0, data), reference_dpgp.RefactoringCluster.single(0, data)
    steps = [("join", j) for j in (3, 7, 12, 20, 5)] + [("leave", j) for j in (7, 0, 20)] + [("join", 9)]
    for action, j in steps:
        if action == "join":
            np.testing.assert_allclose(fast.log_predictive(j), slow.log_predictive(j), rtol=1e-9)
            fast, slow = fast.joined(j), slow.joined(j)
        else:
            fast, slow = fast.without(j), slow.without(j)
        assert fast.members == slow.members
        np.testing.assert_allclose(fast.chol, slow.chol, atol=1e-10)
        np.testing.assert_allclose(fast.white_v, slow.white_v, atol=1e-10)
    for j in (1, 2, 23, 3, 12, 9):  # non-members, then leave-one-out of members
        np.testing.assert_allclose(fast.log_predictive(j), slow.log_predictive(j), rtol=1e-9)


def test_compiled_chain_equals_the_python_block_chain(reference_dpgp_blocks):
    """The same draws, the same kept partition (fields and member order), its score and the stream's end state."""
    for seed, per_field, settings in ((4, 3, GibbsSettings()), (5, 6, GibbsSettings(burn_in=60, samples=10)),
                                      (6, 2, GibbsSettings(burn_in=30, samples=6, thinning=2, alpha=3.0))):
        data = _gibbs_data(seed, per_field)
        fast_rng, slow_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        fast = sample_assignments(data, fast_rng, settings)
        slow = reference_dpgp_blocks.sample_assignments(data, slow_rng, settings)
        assert fast == slow
        assert fast_rng.bit_generator.state == slow_rng.bit_generator.state


def test_gibbs_chain_matches_the_refactoring_reference(reference_dpgp):
    settings = GibbsSettings(burn_in=15, samples=4, thinning=2)
    for seed in (2, 3):
        data = _gibbs_data(seed)
        fast = sample_assignments(data, np.random.default_rng(seed), settings)
        slow = reference_dpgp.sample_assignments(data, np.random.default_rng(seed), settings)
        assert {frozenset(g) for g in fast[0]} == {frozenset(g) for g in slow[0]}
        assert fast[1] == slow[1]  # the kept sample's score is refactored from the partition
