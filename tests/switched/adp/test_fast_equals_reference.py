"""The fast hybrid ADP learner gives the same bits as its slow reference (``reference_adp.py``).

Fast: with ``jit`` the per-seed functions are compiled from templates that read their baked
scales from an input (one cached library for every seed); the updates and the
Levenberg-Marquardt Jacobians are evaluated into numpy through CasADi's buffers.
Reference: the same functions called through ``DM``, compiled per seed by CasADi's JIT or
evaluated by the virtual machine.
"""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from sensorplan.models.switched import chapter6_example
from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.ocp.codegen import NumpyFunction, constants_as_input
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, hybrid_adp, preset
from sensorplan.studies.catalog.hybrid_adp import options_for

SMALL = dict(critic_hidden=(8, 8), actor_hidden=(5, 5), mode_hidden=(4,), n_init_samples=30, init_iterations=40,
             classifier_iterations=30, T=30, M=10, max_cycles=3, tol=0.0)
SENSOR = dict(critic_hidden=(8, 8), actor_hidden=(6, 6), mode_hidden=(4,), n_init_samples=30, init_iterations=40,
              classifier_iterations=30, init="constant", init_control=(0.5, 0.0), max_cycles=3, tol=0.0)


@pytest.fixture(scope="module")
def reference(load_reference):
    return load_reference(__file__, "reference_adp")


def _assert_same_run(fast, slow):
    assert [h.as_dict() for h in fast.history] == [h.as_dict() for h in slow.history]
    for part in ("critic", "actor", "mode"):
        np.testing.assert_array_equal(getattr(fast.weights, part), getattr(slow.weights, part))
    np.testing.assert_array_equal(fast.rollout.x, slow.rollout.x)


@pytest.mark.parametrize("variant", ["default", "dissertation"])
def test_appendix_b_cycle_equals_the_reference(reference, variant):
    """At the quick grid's settings (critic 2 x 30, N = 20, 3 cycles): a last-bit change (e.g. a scale
    factor CasADi no longer folds into ``B``) shows in the weights by the second cycle."""
    options = options_for({"horizon": 20, "variant": variant, "learning_rate": 5e-2, "critic_width": 30,
                           "max_cycles": 3})
    lq = chapter6_example(N=20)
    for seed in (1, 2):
        fast = hybrid_adp(lq, options, seed=seed)
        slow = reference.hybrid_adp(lq, reference.ADPOptions(**options.__dict__), seed=seed)
        _assert_same_run(fast, slow)


def test_compiled_appendix_b_cycle_equals_the_reference(reference, monkeypatch, tmp_path):
    monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path))
    options = ADPOptions(**{**preset("dissertation").__dict__, **SMALL, "jit": True})
    lq = chapter6_example(N=12)
    fast = hybrid_adp(lq, options, seed=1)
    slow = reference.hybrid_adp(lq, reference.ADPOptions(**{**options.__dict__, "jit": False}), seed=1)
    _assert_same_run(fast, slow)


@pytest.mark.parametrize("changes", [{"share_costate": False}, {"critic_target": "bootstrap", "optimiser": "gd",
                                                                 "critic_weighting": "relative"}])
def test_critics_trained_apart_or_on_bootstrap_targets_equal_the_reference(reference, changes):
    """Masks per mode (the critics then differ and are trained together) and relative weights of
    bootstrapped targets (recomputed every iteration from the one shared critic)."""
    options = ADPOptions(**{**SMALL, **changes})
    lq = chapter6_example(N=12)
    fast = hybrid_adp(lq, options, seed=3)
    slow = reference.hybrid_adp(lq, reference.ADPOptions(**options.__dict__), seed=3)
    _assert_same_run(fast, slow)
    if changes.get("share_costate") is False:
        assert not np.array_equal(fast.weights.critic[:, 0], fast.weights.critic[:, 1])


def test_one_critic_gradient_is_each_column_of_equal_critics():
    """The gradient of one critic equals every column of the joint gradient of E equal critics, and the
    residual is the same, bit for bit."""
    from sensorplan.solvers.switched.adp.hybrid import initialise

    learner, w = initialise(chapter6_example(N=12), ADPOptions(**SMALL), seed=2)
    roll = learner.simulate(w)
    X, _, _, b, A, mask = learner.critic_inputs(w, [roll])
    targets = learner.backward_costates(b, A, roll.x[-1])
    weighted = mask * learner.sample_weights(targets)
    critic = w.critic[:, :1] + 0.01 * np.random.default_rng(0).standard_normal(w.critic[:, :1].shape)
    joint, joint_residual = learner.critic_gradient(np.repeat(critic, 2, axis=1), X, learner.k_all, targets, weighted)
    one, one_residual = learner.shared_critic_gradient(critic, X, learner.k_all, targets, weighted[:1])
    assert joint.tobytes() == np.repeat(one, 2, axis=1).tobytes()
    assert joint_residual.tobytes() == one_residual.tobytes()


def test_descent_cycle_equals_the_reference(reference):
    options = preset("descent", **SENSOR)
    sensor = SwitchedSensor(N=6, dt=0.5)
    fast = hybrid_adp(sensor, options, seed=4)
    slow = reference.hybrid_adp(sensor, reference.ADPOptions(**options.__dict__), seed=4)
    _assert_same_run(fast, slow)


def test_compiled_learner_equals_the_reference(reference, monkeypatch, tmp_path):
    """``jit``: the functions compiled (C compiler, cached in a fresh folder) give the virtual machine's bits."""
    monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path))
    options = dataclasses.replace(preset("descent", **SENSOR), jit=True, max_cycles=2)
    sensor = SwitchedSensor(N=6, dt=0.5)
    fast = hybrid_adp(sensor, options, seed=5)
    slow = reference.hybrid_adp(sensor, reference.ADPOptions(**{**options.__dict__, "jit": False}), seed=5)
    _assert_same_run(fast, slow)


def test_constants_as_input_keeps_the_bits_and_shares_the_template():
    x, w = ca.SX.sym("x", 2), ca.SX.sym("w", 2)

    def baked(scale):
        y = ca.tanh(ca.dot(w, x / ca.DM(scale))) * ca.DM(scale[0])
        return ca.Function("f", [x, w], [ca.gradient(0.5 * (y / ca.DM(scale[1])) ** 2, w)])

    templates = []
    for scale in (np.array([0.7, 3.3]), np.array([1.9, 0.4])):
        f = baked(scale)
        template, values = constants_as_input(f)
        args = (np.array([0.3, -1.2]), np.array([2.0, 0.5]))
        assert np.array_equal(np.asarray(template(*args, values)), np.asarray(f(*args)))
        templates.append(template.serialize())
    assert templates[0] == templates[1]


def test_numpy_function_returns_the_call_outputs():
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x, ca.SX.sym("unused")], [ca.sin(x) @ x.T, ca.sumsqr(x)])
    args = (np.array([0.1, 2.0, -3.0]), 1.0)
    fast = NumpyFunction(f)(*args)
    for mine, theirs in zip(fast, f(*args)):
        np.testing.assert_array_equal(mine, theirs.full())
    with pytest.raises(ValueError, match="input 0"):
        NumpyFunction(f)(np.zeros(2), 1.0)
