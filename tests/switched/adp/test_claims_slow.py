"""Acceptance runs of hybrid ADP (slow; `pytest -m slow tests/switched/adp`); results in docs/deviations.md."""
import numpy as np
import pytest

from sensorplan.models.switched import chapter6_example
from sensorplan.models.switched_nonlinear import SwitchedSensor
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, hybrid_adp, solve_switched_lq_adp
from sensorplan.solvers.switched.sensor_reference import minlp


def _instants(modes):
    modes = np.asarray(modes)
    return list(np.flatnonzero(modes[1:] != modes[:-1]) + 1)


def _ten_seed_table(options, exact):
    """Per seed: gaps per cycle, first cycle within 1%, switching instants, and whether the acceptance line holds."""
    rows = []
    for seed in range(10):
        result = solve_switched_lq_adp(chapter6_example(), options, seed)
        gaps = np.array([h.cost for h in result.history]) / exact.cost - 1
        a, b = _instants(result.rollout.modes), _instants(exact.modes)
        instants_ok = len(a) == len(b) and all(abs(i - j) <= 2 for i, j in zip(a, b))
        within = np.flatnonzero(gaps <= 0.01)
        first = int(within[0]) if within.size else None
        rows.append((seed, gaps, first, a, first is not None and instants_ok))
        print(f"seed {seed}: gap per cycle (%) {' '.join(f'{100 * g:.4f}' for g in gaps)}; "
              f"first within 1 % at cycle {first}; switching instants {[int(i) for i in a]}")
    return rows


@pytest.mark.slow
def test_default_adp_within_one_percent_in_ten_cycles_for_8_of_10_seeds():
    """The acceptance line with the defaults (settings of 6.3; docs/deviations.md). Measured 2026-12-12:
    10/10 seeds, within 1 % from cycle 3, gaps at cycle 10 <= 0.06 %, instants within 2 steps of (19, 34, 96)."""
    switched_lqr = pytest.importorskip("sensorplan.solvers.switched.exact")
    exact = switched_lqr.solve_exact(chapter6_example())
    rows = _ten_seed_table(ADPOptions(max_cycles=10, tol=0.0, jit=True), exact)
    assert sum(ok for *_, ok in rows) >= 8
    assert sum(first is not None and first <= 5 for _, _, first, _, _ in rows) >= 8  # Fig. 6.3: within five cycles


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="Appendix B as printed: gaps ~11% (docs/deviations.md)")
def test_printed_adp_within_one_percent_in_ten_cycles_for_8_of_10_seeds():
    switched_lqr = pytest.importorskip("sensorplan.solvers.switched.exact")
    from sensorplan.solvers.switched.adp.hybrid import preset

    exact = switched_lqr.solve_exact(chapter6_example())
    rows = _ten_seed_table(preset("dissertation", max_cycles=10, tol=0.0, jit=True), exact)
    assert sum(ok for *_, ok in rows) >= 8


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="Appendix B as printed: ADP ends far above the multiple-shooting optimum")
def test_appendix_b_adp_within_two_percent_of_multiple_shooting_on_the_nonlinear_problem():
    model = SwitchedSensor()
    reference = minlp(model)
    result = hybrid_adp(model, ADPOptions(init="zero", max_cycles=10, tol=0.0), seed=0)
    assert result.rollout.cost <= 1.02 * reference.cost


@pytest.mark.slow
def test_backward_adam_variant_within_one_percent_in_ten_cycles_for_8_of_10_seeds():
    """The earlier variant (absolute loss, plain networks). Measured 2026-12-12: 10/10 seeds within 1% from
    cycle 2; switching instants within 2 steps for 4/10."""
    switched_lqr = pytest.importorskip("sensorplan.solvers.switched.exact")
    from sensorplan.solvers.switched.adp.hybrid import preset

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
    from sensorplan.solvers.switched.adp.hybrid import preset

    model = SwitchedSensor()
    reference = minlp(model)
    for seed in range(3):
        options = preset("descent", init="constant", init_control=(0.5, 0.0), tol=0.0)
        result = hybrid_adp(model, options, seed=seed)
        costs = [h.cost for h in result.history]
        assert all(b <= a for a, b in zip(costs, costs[1:]))
        assert result.rollout.cost <= 1.02 * reference.cost, (seed, result.rollout.cost, result.rollout.modes)
