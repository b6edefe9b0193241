"""Receding-horizon warm starts, atomic declarations, and variable bounds against the same bounds written as
constraints."""
import importlib.util
import pathlib

import casadi as ca
import numpy as np
import pytest

from sensorplan.models import unicycle
from sensorplan.models.errors import InputError
from sensorplan.ocp import OCP, FreeTime
from sensorplan.ocp.unicycle import straight_line_guess

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_receding_horizon_warm_starts_take_three_times_fewer_iterations():
    spec = importlib.util.spec_from_file_location("rh", ROOT / "examples" / "receding_horizon_unicycle.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.run(steps=8)  # the example asserts that warm and cold optima agree
    assert sum(result["cold"]) >= 3 * sum(result["warm"]), result
    with pytest.raises(InputError, match="warm"):
        example.tracking_ocp().solve(params={"x0": np.zeros(4)}, warm="previous")


def test_rejected_declarations_change_nothing():
    ocp = OCP(N=5, T=1.0)
    x = ocp.state("x", 2)
    p = ocp.parameter("p")
    with pytest.raises(InputError, match="parameter"):
        ocp.set_bounds(ca.vertcat(x[0], p), -1, 1)  # x[0] is fine, p is not: nothing may be bounded
    np.testing.assert_array_equal(ocp._stacked_bounds("state")[0], [-np.inf, -np.inf])
    with pytest.raises(InputError, match="bounds lb"):
        ocp.set_bounds(x, "a", 1)
    with pytest.raises(InputError, match="final constraint lb"):
        ocp.subject_to_final(ocp.bounded("low", x[0], 1))
    with pytest.raises(InputError, match="comparison"):
        ocp.subject_to_final(ocp.bounded(0, x[0] <= 1, 1))
    with pytest.raises(InputError, match="final constraint"):  # the second row is bad: the first is not kept
        ocp.subject_to_final(ca.vertcat(x[0] == 1, ca.SX.sym("z") == 0))
    assert ocp._final.g == []


def _unicycle(N, bounds_as_bounds):
    ocp = OCP(N=N, T=FreeTime(guess=10.0, lb=1e-2, ub=1e4))
    x, u = ocp.state("x", 4), ocp.control("u", 2)
    goal = ocp.parameter("goal", 3)
    ocp.set_ode(unicycle.ode_rhs(x, u), integrator="rk4", substeps=2)
    ocp.minimize_time()
    b = unicycle.Bounds()
    lower, upper = [-b.a_max, -b.w_max], [b.a_max, b.w_max]
    if bounds_as_bounds:
        ocp.set_bounds(u, lower, upper)
        ocp.set_bounds(x[3], -b.v_max, b.v_max)
    else:
        ocp.subject_to(ocp.bounded(lower, u, upper))
        ocp.subject_to(ocp.bounded(-b.v_max, x[3], b.v_max))
    ocp.subject_to_initial(x == 0)
    ocp.subject_to_final(x[:2] == goal[:2])
    ocp.subject_to_final(x[3] == 0)
    ocp.subject_to_final(ca.sin(x[2] - goal[2]) == 0)
    ocp.subject_to_final(ca.cos(x[2] - goal[2]) >= 0)
    return ocp


def test_variable_bounds_cost_no_more_iterations_than_the_same_bounds_as_constraints():
    # declared: over 8 seeded goals at N=50, from the straight-line guess, the total IPOPT iterations with
    # set_bounds are at most 1.05x those with subject_to(bounded(...)), with as many successes. (From the
    # all-zero guess the two forms take different, long paths through this nonconvex NLP, either one the
    # longer depending on the goal: that is sensitivity to a poor start, not a cost of variable bounds.)
    goals = np.random.default_rng(3).uniform([-10, -10, -np.pi], [10, 10, np.pi], size=(8, 3))
    as_bounds, as_constraints = _unicycle(50, True), _unicycle(50, False)
    iterations, successes = {True: 0, False: 0}, {True: 0, False: 0}
    for goal in goals:
        guess = straight_line_guess([0, 0, 0], goal, 50)
        for form, ocp in ((True, as_bounds), (False, as_constraints)):
            sol = ocp.solve(params={"goal": goal}, guess=guess, solver="ipopt", strict=False)
            iterations[form] += sol.iterations
            successes[form] += sol.success
    assert iterations[True] <= 1.05 * iterations[False], iterations
    assert successes[True] >= successes[False], successes
