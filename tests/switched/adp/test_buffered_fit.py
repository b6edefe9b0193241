"""The supervised fits evaluate their CasADi (loss, grad) through the buffer interface; the
iterates are bit for bit those of plain ``Function`` calls (the slow reference below)."""
import numpy as np

from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.adp.functions import regression_function
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, Adam, _adam, initialise
from sensorplan.solvers.switched.adp.problem import from_switched_lq


def reference_adam(loss_and_grad, w0, data, iterations, rate=1e-2):
    """Adam with one ordinary ``Function`` call (numpy -> DM conversion of all data) per iteration."""
    w, optimiser = np.array(w0, dtype=float), Adam(rate)
    for _ in range(iterations):
        w = optimiser.step(w, np.asarray(loss_and_grad(w, *data)[1]).reshape(w.shape))
    return w


def test_buffered_fit_is_bitwise_the_plain_calls():
    lq = chapter6_example(N=10)
    problem = from_switched_lq(lq)
    learner, w = initialise(problem, ADPOptions(init_iterations=5, classifier_iterations=5), seed=3, lq=lq)
    nets = learner.nets
    S = 40
    rng = np.random.default_rng(0)
    X, K = rng.normal(size=(problem.n_states, S)), rng.integers(0, 10, size=(1, S)).astype(float)
    target = rng.normal(size=(problem.n_states, S))
    fit = regression_function(nets.critic, nets.critic_net.n_weights, [problem.n_states, 1], problem.n_states,
                              learner.scales.lambda_scale, S)
    fast = _adam(fit, w.critic[:, 0], (X, K, target), 60)
    slow = reference_adam(fit, w.critic[:, 0], (X, K, target), 60)
    np.testing.assert_array_equal(fast, slow)
    assert not np.array_equal(fast, w.critic[:, 0])
