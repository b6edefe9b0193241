"""Hybrid ADP (Section 6.2, Appendix B): AD derivatives, Lemma 3, determinism, references."""
import casadi as ca
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedProblem, chapter6_example
from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.solvers.switched.adp.functions import dhp_terms_function, origin_is_equilibrium
from sensorplan.solvers.switched.adp.hybrid import (
    ADPOptions, HybridADP, hybrid_adp, initialise, preset, solve_switched_lq_adp)
from sensorplan.solvers.switched.adp.problem import mode_functions
from sensorplan.solvers.switched.adp.networks import MLP

SMALL = dict(critic_hidden=(8, 8), actor_hidden=(6, 6), mode_hidden=(6,), T=60, M=30, n_init_samples=60,
             init_iterations=150, classifier_iterations=100)


def _central_jacobian(f, x, h=1e-6):
    cols = []
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = h
        cols.append((np.asarray(f(x + e)).ravel() - np.asarray(f(x - e)).ravel()) / (2 * h))
    return np.column_stack(cols)


def test_mlp_derivatives_match_finite_differences():
    rng = np.random.default_rng(1)
    net = MLP(3, 2, (7, 5))
    f = net.function()
    z, w = ca.SX.sym("z", 3), ca.SX.sym("w", net.n_weights)
    jac = ca.Function("jacobians", [z, w], [ca.jacobian(f(z, w), z), ca.jacobian(f(z, w), w)])
    for _ in range(5):
        z0, w0 = rng.normal(size=3), net.initial_weights(rng)
        J_z, J_w = (np.asarray(v) for v in jac(z0, w0))
        np.testing.assert_allclose(J_z, _central_jacobian(lambda zz: f(zz, w0), z0), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(J_w, _central_jacobian(lambda ww: f(z0, ww), w0), rtol=1e-6, atol=1e-8)


@pytest.fixture(scope="module")
def lq_learner():
    lq = chapter6_example(N=20)
    learner, w = initialise(lq, ADPOptions(**SMALL), seed=3)
    return lq, learner, w


def test_scaled_network_derivatives_match_finite_differences(lq_learner):
    """dc/dx, dc/dw, dlambda/dx, dlambda/dw of the scaled networks: AD vs central differences."""
    _, learner, w = lq_learner
    nets = learner.nets
    rng = np.random.default_rng(2)
    x, k = ca.SX.sym("x", 2), ca.SX.sym("k")
    for fun, weights in ((nets.actor, w.actor[:, 0]), (nets.critic, w.critic[:, 1])):
        wsym = ca.SX.sym("w", len(weights))
        y = fun(x, k, wsym, learner.s)
        jac = ca.Function("jacobians", [x, k, wsym], [ca.jacobian(y, x), ca.jacobian(y, wsym)])
        for _ in range(3):
            x0, k0 = rng.uniform(-0.6, 0.6, 2), float(rng.integers(0, 20))
            J_x, J_w = (np.asarray(v) for v in jac(x0, k0, weights))
            scale = max(np.abs(J_x).max(), 1.0)
            np.testing.assert_allclose(J_x, _central_jacobian(lambda xx: fun(xx, k0, weights, learner.s), x0),
                                       rtol=1e-5, atol=1e-7 * scale)
            np.testing.assert_allclose(J_w, _central_jacobian(lambda ww: fun(x0, k0, ww, learner.s), weights, 1e-6),
                                       rtol=1e-5, atol=1e-7 * max(np.abs(J_w).max(), 1.0))


def test_dhp_terms_are_total_derivatives(lq_learner):
    """b = d/dx L(x, c(x)), A = d/dx f(x, c(x)) (chain rule through the actor) against FD."""
    lq, learner, w = lq_learner
    p = learner.problem
    x0, k0 = np.array([0.3, -0.2]), 4.0
    f_single = dhp_terms_function(p, learner.nets, learner.s)
    b, A = (np.asarray(v) for v in f_single(x0, k0, w.actor))
    for nu in range(2):
        L = lambda x: p.stage[nu](x, learner.nets.actor(x, k0, w.actor[:, nu], learner.s))
        f = lambda x: p.dynamics[nu](x, learner.nets.actor(x, k0, w.actor[:, nu], learner.s))
        np.testing.assert_allclose(b[:, nu], _central_jacobian(L, x0).ravel(), rtol=1e-6)
        np.testing.assert_allclose(A[:, nu].reshape(2, 2, order="F"), _central_jacobian(f, x0), rtol=1e-6,
                                   atol=1e-9)


def test_backward_costates_solve_the_dhp_recurrence(lq_learner):
    """The T >> 1 limit of Lemma 1: lambda(k) = b + A' lambda(k+1), lambda(N) = dphi/dx (6.8), and for a
    linear policy it equals the gradient of the closed-loop cost-to-go (checked by FD on x(k))."""
    lq, learner, w = lq_learner
    roll = learner.simulate(w)
    _, _, _, b, A, _ = learner.critic_inputs(w, [roll])
    lam = learner.backward_costates(b, A, roll.x[-1])
    np.testing.assert_allclose(lam[:, -1], b[:, -1] + A[:, -1].reshape(2, 2, order="F").T
                               @ (2 * lq.Pf @ roll.x[-1]), rtol=1e-12)
    # cost-to-go from x(0) with the same policy and modes: its FD gradient is lambda(0)
    def cost_to_go(x0):
        X, cost = np.asarray(x0, float), 0.0
        for k, mode in enumerate(roll.modes):
            u = np.asarray(learner.nets.actor(X, k, w.actor[:, mode - 1], learner.s)).ravel()
            cost += float(learner.problem.stage[mode - 1](X, u))
            X = learner.problem.step(mode, X, u)
        return cost + float(learner.problem.terminal(X))
    np.testing.assert_allclose(lam[:, 0], _central_jacobian(cost_to_go, roll.x[0], 1e-6).ravel(), rtol=1e-5)


def test_small_actor_step_does_not_increase_cost(lq_learner):
    """Lemma 3: with the critic adapted to the current policy, an actor update (6.13) with a small
    learning rate and the discrete actor held fixed does not increase the cost (6.17)."""
    lq, learner, w0 = lq_learner
    w = w0.copy()
    roll = learner.simulate(w)
    options = ADPOptions(**{**SMALL, "critic_target": "backward", "optimiser": "adam", "eta": 1e-2,
                              "T": 300, "epsilon": 1e-4, "M": 5})
    learner_small = HybridADP(learner.problem, options, learner.scales)
    learner_small.adapt_critic(w, [roll])
    learner_small.adapt_actors(w, [roll])
    after = learner_small.simulate(w)
    assert np.array_equal(after.modes, roll.modes)
    assert after.cost < roll.cost


def test_identical_seeds_give_identical_results():
    lq = chapter6_example(N=15)
    options = ADPOptions(**{**SMALL, "max_cycles": 2, "T": 20, "M": 10})
    a = solve_switched_lq_adp(lq, options, seed=7)
    b = solve_switched_lq_adp(lq, options, seed=7)
    assert [h.as_dict() for h in a.history] == [h.as_dict() for h in b.history]
    np.testing.assert_array_equal(a.rollout.u, b.rollout.u)


def test_anchored_networks_vanish_at_the_origin_of_a_regulator(lq_learner):
    """The chapter-6 problem is a regulator, so by default critic and actors output exactly 0 at x = 0;
    the nonlinear sensor problem is not, and its networks stay plain."""
    _, learner, w = lq_learner
    assert origin_is_equilibrium(learner.problem)
    assert not origin_is_equilibrium(mode_functions(SwitchedSensor(N=5)))
    rng = np.random.default_rng(4)
    for k in (0.0, 7.0, 19.0):
        wl, wc = learner.nets.critic_net.initial_weights(rng), learner.nets.actor_net.initial_weights(rng)
        np.testing.assert_array_equal(np.asarray(learner.nets.critic(np.zeros(2), k, wl, learner.s)).ravel(), 0.0)
        np.testing.assert_array_equal(np.asarray(learner.nets.actor(np.zeros(2), k, wc, learner.s)).ravel(), 0.0)
        assert np.abs(np.asarray(learner.nets.critic(np.array([0.1, -0.2]), k, wl, learner.s))).max() > 0
    plain = HybridADP(learner.problem, ADPOptions(**SMALL, anchor="none"), learner.scales)
    assert np.abs(np.asarray(plain.nets.critic(np.zeros(2), 3.0, w.critic[:, 0], plain.s))).max() > 0


def test_relative_critic_weights_normalise_the_costate_errors(lq_learner):
    _, learner, _ = lq_learner
    s = learner.scales.lambda_scale
    targets = np.column_stack([s * 1.0, s * 0.1, s * 0.01, s * 1e-9])  # |.| = sqrt(2), ..., below the floor
    weights = learner.sample_weights(targets).ravel()
    assert weights.mean() == pytest.approx(1.0)
    np.testing.assert_allclose(weights[:3] / weights[0], [1.0, 1e2, 1e4])
    assert weights[3] == pytest.approx(weights[0] * 1e6)  # floor: 1e-3 of the largest
    absolute = HybridADP(learner.problem, ADPOptions(**SMALL, critic_weighting="absolute"), learner.scales)
    np.testing.assert_array_equal(absolute.sample_weights(targets), np.ones((1, 4)))


def test_dissertation_preset_is_appendix_b_as_printed():
    printed = preset("dissertation")
    assert (printed.critic_target, printed.optimiser, printed.critic_weighting, printed.anchor) == (
        "bootstrap", "gd", "absolute", "none")
    defaults = ADPOptions()
    for options in (printed, defaults):  # the settings stated in Section 6.3
        assert (options.critic_hidden, options.actor_hidden, options.eta, options.epsilon, options.T,
                options.M, options.init) == ((30, 30), (10, 10), 5e-2, 5e-2, 400, 100, "6.21")
    assert preset("default") == defaults
    with pytest.raises(InputError, match="preset"):
        preset("best")


def test_bad_options_raise_input_error():
    with pytest.raises(InputError, match="init"):
        ADPOptions(init="random")
    with pytest.raises(InputError, match="eta"):
        ADPOptions(eta=0.0)
    with pytest.raises(InputError, match="critic_target"):
        ADPOptions(critic_target="td")
    with pytest.raises(InputError, match="critic_weighting"):
        ADPOptions(critic_weighting="squared")
    with pytest.raises(InputError, match="anchor"):
        ADPOptions(anchor="x0")
    with pytest.raises(InputError, match="init"):
        hybrid_adp(SwitchedSensor(N=5), ADPOptions(init="lqr"))


def test_switched_lq_and_sensor_are_switched_problems_with_consistent_functions():
    lq = chapter6_example(N=12)
    assert isinstance(lq, SwitchedProblem) and isinstance(SwitchedSensor(N=5), SwitchedProblem)
    rng = np.random.default_rng(5)
    modes, u = rng.integers(1, 3, size=12), rng.normal(size=(12, 1))
    functions = mode_functions(lq)
    np.testing.assert_allclose(functions.simulate(modes, u), lq.simulate(modes, u), rtol=1e-13, atol=1e-14)
    assert functions.cost(modes, u) == pytest.approx(lq.cost(modes, u), rel=1e-13)


def test_result_is_the_best_policy_of_all_cycles():
    lq = chapter6_example(N=15)
    result = solve_switched_lq_adp(lq, ADPOptions(**{**SMALL, "max_cycles": 3, "T": 20, "M": 10, "tol": 0.0}), seed=1)
    costs = [h.cost for h in result.history]
    assert result.rollout.cost == min(costs)
    best = result.history[int(np.argmin(costs))]
    assert result.rollout.modes.tolist() == best.modes
    assert lq.cost(result.rollout.modes, result.rollout.u) == pytest.approx(result.rollout.cost, rel=1e-12)
