"""The vectorised kernels of the treasure hunt and the escape chain give the bits of their
slow references (tests/potential/reference_baselines.py, reference_simulation.py)."""
import numpy as np
import pytest

from sensorplan.models.geometry import Robot, target_goal
from sensorplan.solvers.potential.baselines import cell_decomposition, ird
from sensorplan.solvers.potential.controller import closed_loop_for, simulate_team
from sensorplan.solvers.potential.escape_chain import Settling, converge_all, milestone_pdf
from sensorplan.solvers.potential.treasure_hunt import IP_PARAMETERS, draw_scenario
from sensorplan.studies.catalog.ip_roadmap import trapped_state


def _same_trajectories(fast, slow):
    for a, b in zip(fast, slow, strict=True):
        for name in ("t", "chi", "u", "mode", "lyap", "lyap_dot", "rho"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.measured == b.measured


@pytest.mark.parametrize("kind", ["information", "classical"])
def test_team_planning_only_active_goals_is_bitwise_planning_every_goal(kind, reference_simulation):
    """Goals are computed for a robot's active targets only: same bits as the reference, which
    computes every target's goal at every replan (40 targets, assignments, measurements)."""
    scenario = draw_scenario(np.random.default_rng(11), 40, 17)
    ws, starts = scenario.workspace, list(scenario.starts)
    loop = closed_loop_for(ws, n_robots=3, kind=kind, params=IP_PARAMETERS)
    fast = simulate_team(loop, ws, starts, 10.0, assigned=scenario.assigned)
    assert sum(len(tr.measured) for tr in fast) > 0  # replans happened
    _same_trajectories(fast, reference_simulation.simulate_team(loop, ws, starts, 10.0, assigned=scenario.assigned))


@pytest.mark.parametrize("seed, targets, obstacles", [(0, 15, 10), (1, 27, 24)])
def test_cell_connectivity_graph_is_the_pairwise_reference(seed, targets, obstacles, reference_baselines):
    scenario = draw_scenario(np.random.default_rng(seed), targets, obstacles)
    ws, robot = scenario.workspace, Robot()
    slices = [target_goal(ws.targets[i], robot, scenario.starts[0][:2], ws).slice for i in scenario.assigned[0]]
    observed, void = cell_decomposition.decompose(ws, robot, slices)
    pieces = sum(cell_decomposition.decompose_pieces(ws, robot, slices), [])
    assert [t for piece, _ in pieces for t in piece] == observed + void
    groups = np.concatenate([np.full(len(piece), k if complete else -1) for k, (piece, complete) in enumerate(pieces)])
    slow_graph, slow_pts = reference_baselines.connectivity_graph(observed + void)
    for fast_graph, fast_pts in (cell_decomposition.connectivity_graph(observed + void),
                                 cell_decomposition.connectivity_graph(observed + void, groups.astype(int))):
        np.testing.assert_array_equal(fast_pts, slow_pts)
        assert list(fast_graph.nodes) == list(slow_graph.nodes)
        assert list(fast_graph.edges(data=True)) == list(slow_graph.edges(data=True))


def test_graph_plans_from_predecessors_are_the_dijkstra_paths(monkeypatch, reference_baselines):
    """IRD and CD driven with the reference planner (every Dijkstra path built) give the same run."""
    scenario = draw_scenario(np.random.default_rng(2), 15, 10)
    ws, start, assigned = scenario.workspace, scenario.starts[1], scenario.assigned[1]
    runs = {}
    for planner in ("fast", "reference"):
        if planner == "reference":
            monkeypatch.setattr(ird, "_plan", lambda graph, *args: reference_baselines.plan(graph.graph, *args))
        runs[planner] = [run(ws, start, assigned, 30.0, np.random.default_rng(5))
                         for run in (ird.run_ird, cell_decomposition.run_cell_decomposition)]
    for (fast_measured, fast_states), (slow_measured, slow_states) in zip(runs["fast"], runs["reference"]):
        assert fast_measured == slow_measured
        np.testing.assert_array_equal(fast_states, slow_states)


@pytest.mark.parametrize("scene", ["concave", "two-traps"])
def test_batched_convergence_is_one_converge_per_milestone(scene, reference_baselines):
    """Side by side runs (a batch narrower than the milestones, so columns are reused, and a
    short t_max, so runs end unsettled too) give each milestone's converge exactly."""
    ws, loop, tr = trapped_state(scene)
    qs = milestone_pdf(loop, ws, tr.chi[-1], 12.0).sample(np.random.default_rng(4), 12)
    settling = Settling(chunk=10.0, t_max=20.0)
    fast = converge_all(loop, ws, qs, settling, batch=5)
    slow = reference_baselines.converge_all(loop, ws, qs, settling)
    assert {c.target for c in slow} >= {-1, 0}
    for a, b in zip(fast, slow, strict=True):
        assert (a.target, a.settled) == (b.target, b.settled)
        np.testing.assert_array_equal(a.end, b.end)


def test_vectorised_segment_test_is_the_one_by_one_test():
    scenario = draw_scenario(np.random.default_rng(6), 27, 24)
    free = ird.FreeSpace(scenario.workspace, Robot())
    rng = np.random.default_rng(0)
    starts = rng.uniform(0, 60, (300, 2))
    ends = starts + rng.normal(0, 6, (300, 2))
    expected = [free.segment_free(a, b) for a, b in zip(starts, ends)]
    assert 0 < sum(expected) < len(expected)
    assert free.segments_free(starts, ends).tolist() == expected
