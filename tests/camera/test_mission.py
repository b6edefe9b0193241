"""The camera-intruder mission's learner: cached association probabilities (3.34) stay current."""
import numpy as np

from sensorplan.solvers.camera.dpgp import GibbsSettings, association_probabilities
from sensorplan.solvers.camera.mission import MissionSettings, _Learner, _Target, prior_tracks
from sensorplan.solvers.camera.particle_filter import initial_particles
from sensorplan.models.velocity_fields import simulate_trajectory


def test_association_cache_follows_new_measurements_and_models():
    rng = np.random.default_rng(3)
    settings = MissionSettings(gibbs=GibbsSettings(burn_in=3, samples=2, thinning=1))
    learner = _Learner(prior_tracks("IIP", rng), settings, rng)
    traj = simulate_trajectory(1, rng)
    target = _Target(traj, 0, initial_particles(traj.positions[0], 1.0, learner.model.field_prior(), 10, rng))

    def fresh():
        return association_probabilities(learner.model, target.track())

    assert np.array_equal(learner.weights(target), fresh())  # no measurement: the CRP prior
    for k in range(3):
        target.measurements.append((traj.positions[k], traj.velocities[k], 0.01))
        assert np.array_equal(learner.weights(target), fresh())
    before = learner.weights(target)
    learner.tracks.extend(prior_tracks("LIP", rng))
    learner.refit()
    assert np.array_equal(learner.weights(target), fresh())
    assert learner.weights(target).shape != before.shape or not np.array_equal(learner.weights(target), before)
