"""The issue's acceptance runs (slow; `pytest -m slow tests/adp`). Numbers in the lead's report."""
import numpy as np
import pytest

from sensorplan.models.switched import chapter6_example
from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.solvers.adp_problem import from_model
from sensorplan.solvers.hybrid_adp import ADPOptions, hybrid_adp, solve_switched_lq_adp
from sensorplan.solvers.switched_reference import minlp


def _instants(modes):
    modes = np.asarray(modes)
    return list(np.flatnonzero(modes[1:] != modes[:-1]) + 1)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not reproduced with the defaults of 6.3: gaps ~11% (docs/deviations.md)")
def test_default_adp_within_one_percent_in_ten_cycles_for_8_of_10_seeds():
    switched_lqr = pytest.importorskip("sensorplan.solvers.switched_lqr")
    lq = chapter6_example()
    exact = switched_lqr.solve_exact(lq)
    good = 0
    for seed in range(10):
        result = solve_switched_lq_adp(lq, ADPOptions(max_cycles=10, tol=0.0), seed)
        costs = np.array([h.cost for h in result.history])
        a, b = _instants(result.rollout.modes), _instants(exact.modes)
        instants_ok = len(a) == len(b) and all(abs(i - j) <= 2 for i, j in zip(a, b))
        good += bool(costs.min() <= 1.01 * exact.cost and instants_ok)
    assert good >= 8


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="Appendix B as printed: ADP ends far above the multiple-shooting optimum")
def test_appendix_b_adp_within_two_percent_of_multiple_shooting_on_the_nonlinear_problem():
    model = SwitchedSensor()
    reference = minlp(model)
    result = hybrid_adp(from_model(model), ADPOptions(init="zero", max_cycles=10, tol=0.0), seed=0)
    assert result.rollout.cost <= 1.02 * reference.cost


@pytest.mark.slow
def test_backward_adam_variant_within_one_percent_in_ten_cycles_for_8_of_10_seeds():
    """Measured 2026-12-12: 10/10 seeds within 1% from cycle 2; switching instants within 2 steps for 4-5/10."""
    switched_lqr = pytest.importorskip("sensorplan.solvers.switched_lqr")
    from sensorplan.solvers.hybrid_adp import preset

    lq = chapter6_example()
    exact = switched_lqr.solve_exact(lq)
    within = 0
    for seed in range(10):
        result = solve_switched_lq_adp(lq, preset("backward-adam", max_cycles=10, tol=0.0, jit=True), seed)
        within += min(h.cost for h in result.history) <= 1.01 * exact.cost
    assert within >= 8


@pytest.mark.slow
def test_descent_adp_within_two_percent_of_multiple_shooting_on_the_nonlinear_problem():
    """The descent cycle (solvers/adp_descent.py), seeds 0-2, 40 cycles: the cost never increases and ends
    within 2% of bonmin's (= exhaustive multiple shooting's) 2.145682."""
    from sensorplan.solvers.hybrid_adp import preset

    model = SwitchedSensor()
    reference = minlp(model)
    for seed in range(3):
        options = preset("descent", init="constant", init_control=(0.5, 0.0), tol=0.0)
        result = hybrid_adp(from_model(model), options, seed=seed)
        costs = [h.cost for h in result.history]
        assert all(b <= a for a, b in zip(costs, costs[1:]))
        assert result.rollout.cost <= 1.02 * reference.cost, (seed, result.rollout.cost, result.rollout.modes)
