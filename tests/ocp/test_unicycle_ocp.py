"""The minimum-time unicycle reference OCP and `sensorplan solve unicycle`."""
import json
import subprocess
import sys

import numpy as np
import pytest
from shapely import LineString, unary_union
from shapely.geometry import Polygon, box

from sensorplan.models import unicycle
from sensorplan.models.errors import InputError, SolverError
from sensorplan.ocp.unicycle import exact_clearance, node_spacing, solve_min_time

TOL = 1e-6
PEN = [box(3, -2, 4, 2), box(6, -2, 7, 2), box(3, -2, 7, -1), box(3, 1, 7, 2)]  # walls 1 m thick around (5, 0)
PEN_ARGS = [arg for wall in PEN for arg in
            ("--obstacle", ";".join(f"{x:g},{y:g}" for x, y in np.asarray(wall.exterior.coords)[:-1]))]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", "solve", "unicycle", *args],
                          capture_output=True, text=True, timeout=120)


def _assert_feasible(x, u, t, start, goal):
    x, u, t = np.asarray(x), np.asarray(u), np.asarray(t)
    assert np.all(np.abs(u[:, 0]) <= unicycle.A_MAX + TOL)
    assert np.all(np.abs(u[:, 1]) <= unicycle.W_MAX + TOL)
    assert np.all(np.abs(x[:, 3]) <= unicycle.V_MAX + TOL)
    np.testing.assert_allclose(x[0], [*start, 0.0], atol=TOL)
    np.testing.assert_allclose(x[-1, :2], goal[:2], atol=TOL)
    assert abs(x[-1, 3]) < TOL and abs(np.sin(x[-1, 2] - goal[2])) < TOL and np.cos(x[-1, 2] - goal[2]) > 0
    # the nodes obey the dynamics: re-integrate every interval with a fine RK4
    step = unicycle.rk4_step(20)
    for k in range(len(u)):
        x_next = np.asarray(step(x[k], u[k], t[k + 1] - t[k])).ravel()
        np.testing.assert_allclose(x_next, x[k + 1], atol=1e-4)


def test_cli_json_returns_a_feasible_minimum_time_path():
    result = _cli("--start", "0,0,0", "--goal", "8,4,1.5", "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    for key in ("status", "time", "t", "x", "u", "success", "iterations", "solve_time_s"):
        assert key in out
    assert out["success"] and out["status"] == "Solve_Succeeded"
    assert len(out["x"]) == len(out["t"]) == len(out["u"]) + 1
    _assert_feasible(out["x"], out["u"], out["t"], [0, 0, 0], [8, 4, 1.5])
    # a lower bound on the time: the distance at the top speed
    assert out["time"] >= np.hypot(8, 4) / unicycle.V_MAX


@pytest.mark.parametrize("goal", ["1,2", "a,b,c", "1,2,nan"])
def test_cli_malformed_goal_is_exit_2_one_line(goal):
    result = _cli("--goal", goal, "--json")
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--goal" in lines[0]


def test_minimum_time_is_bang_bang_on_a_straight_line():
    # start and goal on the x axis, heading along it: accelerate at a_max to v_max, cruise, brake.
    d = 10.0
    exact = d / unicycle.V_MAX + unicycle.V_MAX / unicycle.A_MAX  # 5.4 s
    errors = [solve_min_time([0, 0, 0], [d, 0, 0], N=N).T - exact for N in (60, 120)]
    assert 0 <= errors[0] < 2e-3 * exact  # the grid only approximates the switching times (from above)
    assert 0 <= errors[1] < errors[0] / 3


def test_obstacles_are_avoided_with_clearance():
    wall = Polygon([(3, -1), (7, -1), (7, 6), (6, 6), (6, 0), (3, 0)])  # non-convex, in the way
    obstacles = [wall, box(1.5, 3.0, 2.5, 4.0)]
    free = solve_min_time([0, 0, 0], [10, 2, 0])
    sol = solve_min_time([0, 0, 0], [10, 2, 0], obstacles=obstacles, clearance=0.2)
    _assert_feasible(sol.x, sol.u, sol.t, [0, 0, 0], [10, 2, 0])
    assert exact_clearance(sol.x[:, :2], obstacles).min() >= 0.2 - TOL
    xs, _ = sol.sample(np.linspace(0, sol.T, 2000))
    # the substep checks with the v_max h / 2 margin certify the clearance between nodes too
    # (the re-integration differs from the checked RK4 states by the integration error only)
    assert exact_clearance(xs[:, :2], obstacles).min() >= 0.2 - 1e-3
    assert node_spacing(sol) > 0.2  # a node-only check would have allowed cutting in by half of this
    assert exact_clearance(free.x[:, :2], obstacles).min() == 0.0  # the wall is really in the way
    assert sol.T > free.T


def test_bad_inputs_are_named():
    with pytest.raises(InputError, match="start"):
        solve_min_time([0, 0], [1, 1, 0])
    with pytest.raises(InputError, match="clearance"):
        solve_min_time([0, 0, 0], [1, 1, 0], clearance=-1)
    with pytest.raises(InputError, match=r"obstacles\[0\]"):
        solve_min_time([0, 0, 0], [1, 1, 0], obstacles=[[(0, 0), (1, 1), (2, 2)]])


def test_cli_goal_inside_an_obstacle_is_exit_2_naming_goal():
    # bad input caught at the boundary (bad-input corpus); it used to reach IPOPT and exit 3
    result = _cli("--goal", "5,0,0", "--obstacle", "4,-1;6,-1;6,1;4,1", "--json")
    assert result.returncode == 2 and "--goal" in result.stderr and result.stdout == ""


def test_cli_malformed_obstacle_is_exit_2():
    result = _cli("--obstacle", "0,0;1,1", "--json")
    assert result.returncode == 2 and "--obstacle" in result.stderr


def test_turn_in_place_takes_pi_over_w_max():
    # the heading goal is antipodal to the start: the degenerate case of the modulo-2pi goal constraint
    sol = solve_min_time([0, 0, 0], [0, 0, np.pi])
    assert sol.T == pytest.approx(np.pi / unicycle.W_MAX, rel=1e-6)


def test_random_start_goal_pairs_all_converge():
    rng = np.random.default_rng(1)
    obstacles = [box(-2, -2, 2, 2)]
    for _ in range(6):
        start = rng.uniform([-10, -10, -np.pi], [10, 10, np.pi])
        goal = rng.uniform([-10, -10, -np.pi], [10, 10, np.pi])
        sol = solve_min_time(start, goal)
        _assert_feasible(sol.x, sol.u, sol.t, start, goal)
    for _ in range(3):
        start = rng.uniform([-10, -10, -np.pi], [-5, 10, np.pi])
        goal = rng.uniform([5, -10, -np.pi], [10, 10, np.pi])
        sol = solve_min_time(start, goal, obstacles=obstacles, clearance=0.5)
        assert exact_clearance(sol.x[:, :2], obstacles).min() >= 0.5 - TOL


def test_path_never_crosses_an_obstacle_between_nodes():
    # found by the guide (bad-input corpus): with the keep-out at the nodes only, the path hopped a 1 m wall
    # between nodes and IPOPT reported success for a goal walled in on all sides
    sol = solve_min_time([0.0, 0.0, 0.0], [5.0, 0.0, 0.0],
                         obstacles=[np.asarray(p.exterior.coords)[:-1] for p in PEN], strict=False)
    xs, _ = sol.sample(np.linspace(0.0, sol.T, 4000))
    assert not (sol.success and LineString(xs[:, :2]).intersects(unary_union(PEN)))
    assert not sol.success  # the pen is closed: no path exists
    with pytest.raises(SolverError) as failure:
        solve_min_time([0.0, 0.0, 0.0], [5.0, 0.0, 0.0], obstacles=PEN)
    assert failure.value.status == sol.status


def test_cli_unreachable_goal_is_exit_3_with_the_solver_status():
    result = _cli("--goal", "5,0,0", *PEN_ARGS, "--json")
    assert result.returncode == 3, result.stderr
    out = json.loads(result.stdout)
    assert out["solver"] == "ipopt" and out["status"] not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert out["status"] in out["error"]
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and out["status"] in lines[0]
