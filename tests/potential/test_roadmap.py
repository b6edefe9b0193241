"""Information roadmap (4.28)-(4.29) and the Markov-chain bound (4.37)-(4.41)."""
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.solvers.potential.controller import closed_loop_for, goals_from, simulate
from sensorplan.solvers.potential.scenarios import concave_obstacle
from sensorplan.solvers.potential.roadmap import (
    absorbing_chain, escape_until_measured, is_trapped, sampling_grid)
@pytest.fixture(scope="module")
def trapped():
    ws, start = concave_obstacle()
    loop = closed_loop_for(ws)
    tr = simulate(loop, ws, start, t_final=20.0)
    return ws, loop, tr


def test_concave_obstacle_traps_the_ip_controller(trapped):
    ws, loop, tr = trapped
    assert is_trapped(tr) and not tr.measured


def test_sampling_follows_exp_minus_u(trapped):
    ws, loop, tr = trapped
    xi, _ = goals_from(ws, loop.robot, tr.chi[-1, :2])
    grid = sampling_grid(ws, tr.chi[-1], 12.0, xi, params=loop.params)
    assert grid.probabilities.sum() == pytest.approx(1.0)
    ratio = grid.probabilities / np.exp(-grid.potential / loop.params.gain)
    assert np.allclose(ratio, ratio[0], rtol=1e-9)
    pts = grid.sample(np.random.default_rng(0), 4000)
    upper = np.mean(pts[:, 1] > 28.0)  # near T1 (V1 = 0.2)
    lower = np.mean(pts[:, 1] < 12.0)  # near T2 (V2 = 0.1)
    assert upper > lower


def test_escape_reaches_a_target(trapped):
    ws, loop, tr = trapped
    target, iterations, results = escape_until_measured(loop, ws, tr.chi[-1], np.random.default_rng(1))
    assert target in (0, 1) and iterations >= 1
    res = results[-1]
    assert res.path[0] == 0 and res.roadmap.graph.number_of_nodes() >= 2


def test_absorbing_chain_matches_simulation():
    """c = (I - B)^-1 1 <= 1/(1 - gamma) (4.41), and c is the mean number of transient visits."""
    rng = np.random.default_rng(2)
    B = rng.uniform(size=(3, 3))
    B = 0.8 * B / B.sum(axis=1, keepdims=True) * rng.uniform(0.5, 1.0, size=(3, 1))
    chain = absorbing_chain(B)
    assert np.all(chain["c"] <= chain["bound"] + 1e-12)
    visits = []
    for _ in range(4000):
        state, n = 0, 0
        while state >= 0:
            n += 1
            p = np.r_[B[state], 1 - B[state].sum()]
            k = rng.choice(4, p=p)
            state = k if k < 3 else -1
        visits.append(n)
    assert np.mean(visits) == pytest.approx(chain["c"][0], rel=0.05)
    with pytest.raises(InputError):
        absorbing_chain(np.ones(3))
