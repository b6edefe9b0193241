"""Dilated C-target (4.25)-(4.26) and its use in the near mode (4.27) of the switched controller."""
import casadi as ca
import numpy as np
import pytest
import shapely
from shapely import Point

from sensorplan.models import geometry as geo
from sensorplan.models.errors import InputError
from sensorplan.models.potential import PotentialParameters, convex_polygon_distance, pack_convex_polygon
from sensorplan.models.unicycle import Bounds
from sensorplan.solvers.potential.controller import Gains, closed_loop, simulate
from sensorplan.solvers.potential.scenarios import single_target, start_around
from sensorplan.studies.checks import dilation
from sensorplan.studies.checks.potential import normwise

ROBOT = geo.Robot()


def random_goals(rng, n):
    """Goals of random convex targets seen from random positions, half clipped by an obstacle."""
    for k in range(n):
        target = geo.random_convex_polygon(rng, (15.0, 15.0), rng.uniform(1.0, 2.0), int(rng.integers(3, 8)))
        ang = rng.uniform(-np.pi, np.pi)
        x_from = np.array([15.0, 15.0]) + rng.uniform(4.0, 10.0) * np.array([np.cos(ang), np.sin(ang)])
        ws = None
        if k % 2:
            box = shapely.box(-0.5, -0.5, 0.5, 0.5)
            beside = shapely.affinity.translate(box, *(np.array([15.0, 15.0]) + rng.uniform(-3.5, 3.5, 2)))
            obstacles = (beside,) if beside.distance(target) > 0.2 else ()
            ws = geo.Workspace(30.0, 30.0, (target,), obstacles)
        yield target, geo.target_goal(target, ROBOT, x_from, ws)


def test_dilated_c_target_is_the_homothety_of_the_slice():
    """Membership: x in CT'_i iff (x - xi)/delta + xi in PT_i, by direct shapely tests."""
    rng = np.random.default_rng(3)
    for target, goal in random_goals(rng, 30):
        C = rng.uniform(0.05, 0.95) * goal.radius
        ct = geo.dilated_c_target(goal, C)
        extent = np.max(np.linalg.norm(shapely.get_coordinates(goal.slice) - goal.xi, axis=1))
        delta = geo.dilation_scale(goal.slice, goal.xi, goal.radius, C)
        assert delta == pytest.approx((goal.radius - C) / extent, rel=1e-12) and 0 < delta < 1
        lo, hi = np.asarray(goal.slice.bounds[:2]), np.asarray(goal.slice.bounds[2:])
        for p in rng.uniform(lo - 0.2, hi + 0.2, (200, 2)):
            back = (p - goal.xi) / delta + goal.xi
            if abs(goal.slice.exterior.distance(Point(back))) < 1e-9:
                continue
            assert ct.covers(Point(p)) == goal.slice.covers(Point(back))
        # CT'_i lies in the disc of radius r_i - C about xi_i, hence in the inscribed circle and PT_i
        assert np.max(np.linalg.norm(shapely.get_coordinates(ct) - goal.xi, axis=1)) <= goal.radius - C + 1e-9
        assert goal.slice.buffer(1e-9).covers(ct) and ct.covers(Point(goal.xi))
        # every position of CT'_i at heading beta_i measures the target (Def. 1)
        for p in shapely.get_coordinates(ct):
            assert geo.in_c_target(np.r_[p, goal.beta], target, ROBOT)


def test_dilation_margin_must_lie_in_open_interval():
    goal = next(random_goals(np.random.default_rng(0), 1))[1]
    for bad in (0.0, goal.radius, -0.1, 2 * goal.radius):
        with pytest.raises(InputError):
            geo.dilated_c_target(goal, bad)
    with pytest.raises(InputError):
        Gains(dilation=1.0)


def test_symbolic_distance_equals_shapely_distance():
    """convex_polygon_distance (CasADi) == shapely distance to the packed hull, 0 inside."""
    rng = np.random.default_rng(4)
    p = ca.SX.sym("p", 2)
    v = ca.SX.sym("v", 2 * 12)
    f = ca.Function("d", [p, v], [convex_polygon_distance(p, v, 12)])
    for target, goal in random_goals(rng, 20):
        ct = geo.dilated_c_target(goal, 0.4 * goal.radius)
        packed = pack_convex_polygon(ct, 12)
        hull = shapely.MultiPoint(packed.reshape(-1, 2)).convex_hull
        assert ct.convex_hull.buffer(1e-9).covers(hull)  # a subset of the hull's vertices
        if len(ct.convex_hull.exterior.coords) <= 13:
            assert hull.area == pytest.approx(ct.convex_hull.area, rel=1e-12)
        pts = rng.uniform(np.asarray(ct.bounds[:2]) - 1.0, np.asarray(ct.bounds[2:]) + 1.0, (200, 2))
        d = np.asarray(f.map(len(pts))(pts.T, np.tile(packed[:, None], len(pts)))).ravel()
        np.testing.assert_allclose(d, shapely.distance(hull, shapely.points(pts)), atol=1e-12)
        assert np.any(d == 0) and np.any(d > 0)
    point = pack_convex_polygon(Point(1.0, 2.0), 12)  # a goal without dilatation: the point itself
    assert float(f([4.0, 6.0], point)) == pytest.approx(5.0)


def test_the_dilated_check_catches_an_undilated_closed_form():
    rng = np.random.default_rng(5)
    ws, robot, xi, V, active, others, i, packed, clearance = dilation.dilated_scene(rng)
    f = dilation.near_mode_potential(ws, robot, PotentialParameters(), xi, V, active, others, i, packed, clearance)
    q = np.r_[packed[:2] + 0.3, 0.0]  # near CT'_i, where rho_i differs from ||xi_i - x||
    g_ad = np.asarray(f(q)[1]).ravel()
    wrong = dilation.closed_form_gradient(q, xi, V, active, others, ws, robot, PotentialParameters(),
                                          clearance=clearance)
    assert not normwise([(wrong, g_ad)], "x", 1e-7).passed


def test_near_mode_stops_in_the_dilated_c_target():
    """(4.27) with CT'_i: the robot ends inside CT'_i (not at xi_i), at rest, at heading beta_i,
    with Vdot <= 0 (1e-9) and the near-mode acceleration -k1 v wherever it is inside CT'_i."""
    rng = np.random.default_rng(21)
    loop = closed_loop(1, params=PotentialParameters(walls=False), bounds=Bounds.none(), n_slots=0)
    for _ in range(3):
        ws = single_target(rng)
        chi0 = start_around(rng, ws.targets[0].centroid.coords[0])
        goal = geo.target_goal(ws.targets[0], ROBOT, chi0[:2], ws)
        ct = geo.dilated_c_target(goal, loop.gains.dilation_margin(goal.radius))
        tr = simulate(loop, ws, chi0, t_final=30.0, measure=False)
        x = tr.chi[-1, :2]
        assert ct.buffer(1e-6).covers(Point(x)) and np.linalg.norm(x - goal.xi) > 1e-3
        assert abs(tr.chi[-1, 3]) < 1e-3 and abs(np.angle(np.exp(1j * (goal.beta - tr.chi[-1, 2])))) < 1e-3
        assert np.max(tr.lyap_dot) <= 1e-9
        inside = (tr.mode > 0) & np.array([ct.buffer(-1e-6).covers(Point(c[:2])) for c in tr.chi])
        assert inside.any()
        np.testing.assert_allclose(tr.u[inside, 0], -loop.gains.k1 * tr.chi[inside, 3], atol=1e-12)
