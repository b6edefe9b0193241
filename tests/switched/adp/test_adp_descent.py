"""The descent cycle of hybrid ADP (solvers/adp_descent.py) on the nonlinear switched sensor."""
import numpy as np
import pytest

from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, hybrid_adp, initialise, preset
from sensorplan.solvers.switched.adp.descent import DescentCycle, levenberg_marquardt

SMALL = dict(critic_hidden=(10, 10), actor_hidden=(8, 8), mode_hidden=(6,), n_init_samples=60,
             init_iterations=150, classifier_iterations=100, init="constant", init_control=(0.5, 0.0))


@pytest.fixture(scope="module")
def sensor_learner():
    problem = SwitchedSensor(N=8, dt=0.5)
    learner, w = initialise(problem, preset("descent", **SMALL), seed=2)
    return learner, w


def test_levenberg_marquardt_fits_the_critic_to_its_targets(sensor_learner):
    learner, w = sensor_learner
    cycle = DescentCycle(learner)
    roll = learner.simulate(w)
    X, _, _, b, A, _ = learner.critic_inputs(w, [roll])
    targets = learner.backward_costates(b, A, roll.x[-1]) / learner.scales.lambda_scale[:, None]
    before = np.sqrt(np.mean((np.asarray(learner.nets.critic.map(learner.problem.N)(X, learner.k, w.critic[:, 0], learner.s))
                              / learner.scales.lambda_scale[:, None] - targets) ** 2))
    _, after = levenberg_marquardt(cycle.critic_fit, w.critic[:, 0].copy(), X, learner.k, targets)
    assert after < 1e-3 * before


def test_actor_bracket_is_the_gradient_of_the_simulated_cost(sensor_learner):
    """On the modes the policy uses, the bracket of (6.13) ``L_u + f_u' lambda(k+1)`` with the critic fitted
    to the trajectory's costates is the central-difference derivative of the cost (6.17) in the control at
    step k (the other controls of the sequence held), up to the critic's fit error."""
    learner, w0 = sensor_learner
    w = w0.copy()
    p = learner.problem
    cycle = DescentCycle(learner)
    roll = learner.simulate(w)
    cycle.adapt_critic(w, roll)
    _, G = cycle.control_gradients(w, roll)

    def cost(k, j, delta):
        u = roll.u.copy()
        u[k, j] += delta
        return p.cost(roll.modes, u)

    for k in range(p.N):
        fd = [(cost(k, j, 1e-6) - cost(k, j, -1e-6)) / 2e-6 for j in range(2)]
        np.testing.assert_allclose(G[:, roll.modes[k] - 1, k], fd, rtol=5e-3, atol=1e-4)


def test_costates_solve_the_adjoint_recurrence(sensor_learner):
    """The critic targets: lambda(k) = L_x + f_x' lambda(k+1), lambda(N) = dphi/dx (6.8); lambda(0) is the
    derivative of the cost (6.17) in x0 with the control sequence held (central differences)."""
    learner, w = sensor_learner
    p = learner.problem
    roll = learner.simulate(w)
    lam = DescentCycle(learner).costates(roll)

    def cost(x0):
        return p.cost(roll.modes, roll.u, x0)

    fd = [(cost(p.x0 + e) - cost(p.x0 - e)) / 2e-6 for e in 1e-6 * np.eye(p.n_states)]
    np.testing.assert_allclose(lam[:, 0], fd, rtol=1e-5, atol=1e-8)


def test_descent_cycles_never_increase_the_cost_and_improve_it():
    """Lemma 3 made operational: every cycle's simulated cost (6.17) is at most the previous one, and
    four cycles cut it by 10 %; the modes are the discrete actor's (re-simulating its weights gives them)."""
    problem = SwitchedSensor(N=8, dt=0.5)
    options = preset("descent", **SMALL, max_cycles=4, tol=0.0)
    result = hybrid_adp(problem, options, seed=2)
    costs = [h.cost for h in result.history]
    assert all(b <= a for a, b in zip(costs, costs[1:]))
    assert costs[-1] < 0.9 * costs[0]
    learner, _ = initialise(problem, options, seed=2)
    again = learner.simulate(result.weights)
    np.testing.assert_array_equal(again.modes, result.rollout.modes)
    assert again.cost == pytest.approx(result.rollout.cost, rel=1e-12)


def test_study_sensor_rows_and_claim():
    """The hybrid-adp study's sensor rows: run once per grid (other points skipped), monotone cost,
    gap against bonmin; the nonlinear claim reads them."""
    import pandas as pd

    from sensorplan.studies.catalog import hybrid_adp

    point = {"horizon": 20, "variant": "default", "learning_rate": 5e-2, "critic_width": 30, "max_cycles": 2,
             "problem": "sensor"}
    assert hybrid_adp.run({**point, "learning_rate": 50.0}, 1) == {"skipped": True}
    row = hybrid_adp.run(point, 1)
    assert row["monotone"] and row["cycles"] == 2 and len(row["arrays"]["cost_per_cycle"]) == 3
    assert row["final_gap"] >= -1e-6  # bonmin's cost is the reference optimum
    frame = pd.DataFrame([{**point, **{k: v for k, v in row.items() if k != "arrays"}},
                          {**point, "learning_rate": 50.0, "skipped": True}])
    flags = hybrid_adp._sensor_within_two_percent(frame)
    assert flags.iloc[0] == (row["final_gap"] <= 0.02) and pd.isna(flags.iloc[1])  # the skipped row is not a seed


def test_bad_descent_options_raise_input_error():
    from sensorplan.models.errors import InputError

    with pytest.raises(InputError, match="cycle"):
        ADPOptions(cycle="newton")
    with pytest.raises(InputError, match="n_rollouts"):
        ADPOptions(cycle="descent", n_rollouts=2)
    with pytest.raises(InputError, match="init_control"):
        initialise(SwitchedSensor(N=4), ADPOptions(init="constant", init_control=(2.0, 0.0)), 0)


def test_descent_cycle_builds_none_of_the_appendix_b_updates():
    learner, w = initialise(SwitchedSensor(N=4, dt=0.5), preset("descent", **SMALL), seed=0)
    DescentCycle(learner)(w, learner.simulate(w))
    assert not {"dhp_terms", "critic_targets", "critic_gradient", "actor_gradient"} & set(vars(learner))
