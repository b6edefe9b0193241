"""Robot-robot repulsion (4.15) during information-roadmap escapes (4.28)-(4.29)."""
import numpy as np
import shapely

from sensorplan.models.geometry import Robot, Workspace
from sensorplan.solvers.potential.controller import Gains, goals_from
from sensorplan.solvers.potential.scenarios import concave_obstacle
from sensorplan.solvers.potential.roadmap import build_roadmap, connect, local_planner, sampling_grid
R = Robot().radius


def separation(states, other):
    return float(np.min(np.linalg.norm(np.asarray(states)[:, :2] - np.asarray(other)[:2], axis=1)) - 2 * R)


def test_local_planner_is_repelled_by_a_waiting_robot():
    """A leg straight through a waiting robot collides without (4.15) and keeps clear with it."""
    ws = Workspace(30.0, 30.0, (shapely.box(27, 27, 28, 28),), (shapely.box(2, 2, 3, 3),))
    start, goal = np.array([5.0, 15.0, 0.0, 0.0]), np.array([15.0, 15.0, 0.0])
    waiting = np.array([[10.0, 15.6]])
    blind = connect(local_planner(ws), ws, start, goal, t_max=30.0)
    assert blind is not None and separation(blind.chi, waiting[0]) < 0  # drives through the other robot
    seen = connect(local_planner(ws, n_others=1), ws, start, goal, t_max=30.0, others=waiting)
    assert seen is not None and separation(seen.chi, waiting[0]) > 0.5
    assert np.linalg.norm(seen.chi[-1, :2] - goal[:2]) <= Gains().epsilon + 1e-9


def test_two_robots_escaping_in_one_round_keep_their_separation():
    """Two trapped robots escape one after the other (the treasure-hunt round): each roadmap is
    built with the other robot waiting in place, and no escape path touches it."""
    ws, _ = concave_obstacle()
    robots = [np.array([20.0, 20.0, 0.0, 0.0]), np.array([16.5, 20.3, np.pi, 0.0])]
    moved = 0
    for seed in range(2):
        chis = [c.copy() for c in robots]
        rng = np.random.default_rng(seed)
        for r in range(2):
            other = chis[1 - r][:2]
            xi, _ = goals_from(ws, Robot(), chis[r][:2])
            grid = sampling_grid(ws, chis[r], 12.0, xi, resolution=0.5, others=other[None])
            assert np.min(np.linalg.norm(grid.centres - other, axis=1)) > 2 * R  # no milestone on the robot
            road = build_roadmap(ws, chis[r], grid, rng, n_milestones=10, others=other[None])
            path = road.escape_path()
            legs = [(road.edges.get((a, b)) or road.edges[(b, a)]).chi for a, b in zip(path[:-1], path[1:])]
            states = np.vstack([chis[r][None]] + legs)
            assert separation(states, other) > 0
            moved += len(path) > 1
            chis[r] = states[-1].copy()
        assert np.linalg.norm(chis[0][:2] - chis[1][:2]) > 2 * R
    assert moved >= 2  # the escapes did move the robots
