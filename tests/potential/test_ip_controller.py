"""Switched IP controller (4.20)-(4.27): Fig. 5.2 behaviour, Lyapunov (4.30)-(4.35), alpha-dot."""
import numpy as np
import pytest

from sensorplan.models.angles import wrap_angle
from sensorplan.models.errors import InputError
from sensorplan.models.geometry import Robot, in_c_target
from sensorplan.models.potential import PotentialParameters
from sensorplan.models.unicycle import Bounds
from sensorplan.solvers.potential.controller import (
    Gains, ObstacleSlots, closed_loop, closed_loop_for, goals_from, simulate, simulate_team)
from sensorplan.solvers.potential.scenarios import narrow_passage, single_target, start_around

FREE = PotentialParameters(walls=False)  # assumption (ii): no obstacles within d0


@pytest.mark.parametrize("bounds", [Bounds.none(), Bounds()], ids=["unbounded", "bounds-5.1"])
def test_reaches_cylinder_and_heading_from_random_starts(bounds):
    rng = np.random.default_rng(11)
    loop = closed_loop(1, params=FREE, bounds=bounds, n_slots=0)
    for _ in range(6):
        ws = single_target(rng)
        chi0 = start_around(rng, ws.targets[0].centroid.coords[0])
        xi, beta = goals_from(ws, Robot(), chi0[:2])
        tr = simulate(loop, ws, chi0, t_final=40.0, measure=False)
        switched = np.flatnonzero(tr.mode > 0)
        assert switched.size, "never entered the cylinder"
        k = switched[0]
        assert tr.rho[k] <= loop.gains.epsilon
        assert np.all(tr.mode[k:] == 1), "left the cylinder after t_eps"
        assert abs(np.angle(np.exp(1j * (beta[0] - tr.chi[-1, 2])))) < 1e-3
        assert abs(tr.chi[-1, 3]) < 0.05
        assert in_c_target(tr.chi[-1, :3], ws.targets[0], Robot())
        if np.isfinite(bounds.v_max):
            assert np.all(np.abs(tr.chi[:, 3]) <= bounds.v_max + 1e-12)
            assert np.all(np.abs(tr.u[:, 0]) <= bounds.a_max) and np.all(np.abs(tr.u[:, 1]) <= bounds.w_max + 1e-12)


def test_lyapunov_derivative_nonpositive_under_assumptions():
    """(4.32) and (4.35): Vdot = -k1 v^2 - k0 e^2 <= 0 with one target and no obstacles."""
    rng = np.random.default_rng(12)
    loop = closed_loop(1, params=FREE, bounds=Bounds.none(), n_slots=0)
    g = loop.gains
    for _ in range(5):
        ws = single_target(rng)
        chi0 = start_around(rng, ws.targets[0].centroid.coords[0])
        xi, beta = goals_from(ws, Robot(), chi0[:2])
        tr = simulate(loop, ws, chi0, t_final=30.0, measure=False)
        assert np.max(tr.lyap_dot) <= 1e-9
        empty = ObstacleSlots(ws, loop).empty
        alpha = np.array([float(loop.derivatives(c, xi, ws.values, [1], [], empty, [ws.width, ws.height])[3])
                          for c in tr.chi])
        e = np.where(tr.mode > 0, wrap_angle(beta[0] - tr.chi[:, 2]), wrap_angle(alpha - tr.chi[:, 2]))
        np.testing.assert_allclose(tr.lyap_dot, -g.k1 * tr.chi[:, 3] ** 2 - g.k0 * e ** 2, atol=1e-9, rtol=1e-7)
        far = tr.mode == 0
        assert np.all(np.diff(tr.lyap[far]) <= 1e-6) or far.sum() < 2


def test_two_robots_pass_the_narrow_passage_without_collision():
    """Fig. 5.1: robot-robot repulsion (4.15) keeps the discs apart in the passage."""
    ws, starts = narrow_passage()
    loop = closed_loop_for(ws, n_robots=2)
    a, b = simulate_team(loop, ws, starts, t_final=60.0, assigned=[[0], [1]])
    n = min(len(a.t), len(b.t))
    gap = np.linalg.norm(a.chi[:n, :2] - b.chi[:n, :2], axis=1) - 2 * Robot().radius
    assert gap.min() > 0
    assert 0 in a.measured and 1 in b.measured
    for tr in (a, b):
        for o in ws.obstacles:
            from shapely import Point
            assert min(o.distance(Point(c[:2])) for c in tr.chi) > Robot().radius


def test_bad_inputs():
    ws = single_target(np.random.default_rng(0))
    loop = closed_loop(1)
    with pytest.raises(InputError):
        simulate(loop, ws, [1, 2, 3])
    with pytest.raises(InputError):
        Gains(epsilon=1.0, epsilon_exit=0.5)
