"""Information potential (4.9)-(4.19): AD gradient and Hessian, closed form, the verify check."""
import numpy as np
import pytest

from sensorplan.models import geometry as geo
from sensorplan.models.errors import InputError
from sensorplan.models.potential import (PotentialParameters, closed_form_gradient,
                                         information_potential)
from sensorplan.studies.checks import potential as check
from sensorplan.studies.verify import central_difference


def test_printed_obstacle_sign_is_caught():
    """(4.16) as printed (+F_l v_l) disagrees with AD near obstacles."""
    rng = np.random.default_rng(3)
    ws, robot, xi, V, active, others = check.random_scene(rng)
    params = PotentialParameters()
    model = information_potential(ws, robot, params, n_others=2)
    worst = 0.0
    for _ in range(50):
        q = check.collision_free_point(rng, ws, robot, others, params, near_obstacle=True)
        g_ad = np.asarray(model.derivatives(q, xi, V, active, others)[1]).ravel()
        g_cf = closed_form_gradient(q, xi, V, active, others, ws, robot, params)
        g_att = closed_form_gradient(q, xi, V, active, np.zeros(0), ws, robot,
                                     PotentialParameters(d0=1e-9))  # attraction only
        printed = g_att + (g_att - g_cf)  # flips every repulsive term
        worst = max(worst, np.max(np.abs(printed - g_ad)) / np.max(np.abs(g_ad)))
    assert worst > 1e-2


def test_hessian_matches_differences_of_gradient():
    rng = np.random.default_rng(4)
    ws, robot, xi, V, active, others = check.random_scene(rng)
    params = PotentialParameters()
    model = information_potential(ws, robot, params, n_others=2)
    for _ in range(30):
        q = check.collision_free_point(rng, ws, robot, others, params, near_obstacle=False)
        _, g, H = (np.asarray(a) for a in model.derivatives(q, xi, V, active, others))
        grad = lambda z: np.asarray(model.derivatives(z, xi, V, active, others)[1]).ravel()
        H_fd = central_difference(grad, q, step=1e-6)
        assert np.max(np.abs(np.asarray(H) - H_fd)) <= 1e-5 * max(1.0, np.max(np.abs(H)))
        assert np.allclose(np.asarray(H)[2], 0) and float(np.asarray(g).ravel()[2]) == 0.0


def test_target_potential_is_increasing_and_bounded():
    """Properties i)-ii) of 4.4.4: U_trg grows with rho and tends to eta1 sigma V^b."""
    ws = geo.Workspace(100, 100, (geo.random_convex_polygon(np.random.default_rng(0), (50, 50), 1.0),),
                       (), np.array([0.3]))
    p = PotentialParameters(walls=False)
    model = information_potential(ws, params=p)
    xi = np.array([50.0, 50.0])
    values = [float(model.value([50 + r, 50, 0], xi, [0.3], [1], [])) for r in np.linspace(0, 49, 50)]
    assert values[0] == 0 and np.all(np.diff(values) > 0)
    assert values[-1] == pytest.approx(p.gain, rel=1e-3)  # normalised saturation
    off = float(model.value([60, 50, 0], xi, [0.3], [0], []))
    assert off == pytest.approx(p.gain)
    raw = information_potential(ws, params=PotentialParameters(walls=False, normalise=False))
    assert float(raw.value([99, 50, 0], xi, [0.3], [1], [])) == pytest.approx(p.gain * p.eta1 * p.sigma * 0.3, rel=1e-3)


def test_bad_parameters_raise_input_error():
    with pytest.raises(InputError):
        PotentialParameters(d0=0)
