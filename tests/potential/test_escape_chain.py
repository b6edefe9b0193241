"""Markov chain of the roadmap escape (4.37)-(4.41): exact c vs the formula and a simulated chain,
consistency of the gamma estimate with the escape loop, and the bound's interval."""
from functools import lru_cache

import numpy as np
import pytest
import shapely

from sensorplan.models.geometry import Workspace
from sensorplan.solvers.potential import escape_chain
from sensorplan.solvers.potential.controller import closed_loop_for
from sensorplan.solvers.potential.scenarios import two_traps
from sensorplan.studies.catalog import ip_roadmap
from sensorplan.studies.claims import wilson_interval


def simulate_chain(M, m, start, rng, runs):
    """Draws until absorption in a target column (< m), the start included, of the chain with
    transient rows ``M`` (n, m + n)."""
    n = len(M)
    out = np.empty(runs, int)
    for r in range(runs):
        state, draws = start, 0
        while True:
            draws += 1
            k = rng.choice(m + n, p=M[state])
            if k < m:
                break
            state = k - m
        out[r] = draws
    return out


def test_exact_c_solves_the_fundamental_equation_and_respects_the_bound():
    counts = np.array([[80, 10, 6, 4], [30, 10, 20, 40]])  # 2 targets, 2 minima; row sums of B 0.1, 0.6
    est = escape_chain.ChainEstimate(counts, np.zeros((2, 4)), 2)
    chain = est.chain()
    B = counts[:, 2:] / 100
    assert np.allclose(chain["C"], np.linalg.inv(np.eye(2) - B))
    assert np.allclose(chain["c"], B @ chain["c"] + 1)  # C = CB + I of (4.41), times 1
    assert chain["gamma"] == pytest.approx(0.6) and chain["bound"] == pytest.approx(2.5)
    assert np.all(chain["c"] <= chain["bound"]) and chain["c"][0] < chain["bound"] - 1.0  # strict here


def test_equal_row_sums_attain_the_bound():
    """One local minimum, or rows with equal sums (a fixed Q for every minimum): c = 1/(1-gamma)."""
    one = escape_chain.ChainEstimate(np.array([[70, 30]]), np.zeros((1, 4)), 1).chain()
    assert one["c"][0] == pytest.approx(one["bound"]) == pytest.approx(1 / 0.7)
    b = np.array([0.2, 0.15])
    counts = np.column_stack([np.full(2, 65), 100 * np.tile(b, (2, 1))]).astype(int)
    both = escape_chain.ChainEstimate(counts, np.zeros((2, 4)), 1).chain()
    assert np.allclose(both["c"], both["bound"])


def test_c_is_the_mean_number_of_draws_including_the_successful_one():
    counts = np.array([[60, 25, 15], [20, 10, 70]])
    est = escape_chain.ChainEstimate(counts, np.zeros((2, 4)), 1)
    draws = simulate_chain(est.M, 1, 0, np.random.default_rng(3), 6000)
    c0 = est.chain()["c"][0]
    assert abs(draws.mean() - c0) < 4 * draws.std(ddof=1) / np.sqrt(draws.size)
    assert abs((draws - 1).mean() - c0) > 0.5  # counting only the failed draws would be off by one


def test_bootstrap_of_the_chain_is_centred_and_flags_rows_without_targets():
    est = escape_chain.ChainEstimate(np.array([[300, 60, 40], [100, 50, 250]]), np.zeros((2, 4)), 1)
    boot = est.resample(np.random.default_rng(0), 4000)
    chain = est.chain()
    assert np.median(boot["c0"]) == pytest.approx(chain["c"][0], rel=0.03)
    assert np.quantile(boot["gamma"], 0.025) < chain["gamma"] < np.quantile(boot["gamma"], 0.975)
    stuck = escape_chain.ChainEstimate(np.array([[0, 5]]), np.zeros((1, 4)), 1)
    assert stuck.chain()["bound"] == np.inf and np.all(np.isinf(stuck.resample(np.random.default_rng(0), 10)["c0"]))
    again = escape_chain.ChainEstimate.from_json(est.to_json())
    assert np.array_equal(again.counts, est.counts) and again.n_targets == 1


def test_bound_interval_is_the_transformed_wilson_interval():
    one = escape_chain.ChainEstimate(np.array([[160, 40]]), np.zeros((1, 4)), 1)
    out = ip_roadmap.bound_interval(one)
    _, (lo, hi) = wilson_interval(40, 200)
    assert out["gamma_ci95"] == pytest.approx((lo, hi)) and out["bound_ci95"] == pytest.approx((1 / (1 - lo), 1 / (1 - hi)))
    two = escape_chain.ChainEstimate(np.array([[160, 30, 10], [100, 20, 80]]), np.zeros((2, 4)), 1)
    g = ip_roadmap.bound_interval(two)
    assert g["gamma_ci95"][0] < 0.5 < g["gamma_ci95"][1] and g["bound_ci95"][0] < 2.0 < g["bound_ci95"][1]
    assert g["gamma_ci95"][1] - g["gamma_ci95"][0] > wilson_interval(100, 200)[1][1] - wilson_interval(100, 200)[1][0]


# --- the estimate and the escape loop use the same density and the same partition -------------

MINIMA = (np.array([12.0, 20.0, 0.0, 0.0]), np.array([24.0, 20.0, 0.0, 0.0]))


def banded_converge(loop, workspace, q, settling=escape_chain.Settling()):
    """A stand-in closed loop: x < 9 settles at minimum 0, 16 <= x < 26 at minimum 1, else target 0."""
    if q[0] < 9.0:
        return escape_chain.Convergence(-1, MINIMA[0], True)
    if 16.0 <= q[0] < 26.0:
        return escape_chain.Convergence(-1, MINIMA[1], True)
    return escape_chain.Convergence(0, np.r_[q[:3], 0.0], True)


@pytest.fixture(scope="module")
def open_field():
    ws = Workspace(40.0, 40.0, (shapely.box(35.2, 19.2, 36.8, 20.8),), (), np.array([0.2]))
    return ws, closed_loop_for(ws)


def exact_rows(loop, ws, half_width):
    """The f_q mass of each band around each minimum (band edges lie on grid-cell edges, so exact)."""
    rows = []
    for chi in MINIMA:
        grid = escape_chain.milestone_pdf(loop, ws, chi, half_width)
        x, p = grid.centres[:, 0], grid.probabilities
        h0, h1 = p[x < 9.0].sum(), p[(x >= 16.0) & (x < 26.0)].sum()
        rows.append([1 - h0 - h1, h0, h1])
    return np.array(rows)


def test_gamma_estimate_and_escape_loop_agree_with_the_exact_chain(open_field, monkeypatch):
    ws, loop = open_field
    monkeypatch.setattr(escape_chain, "converge", banded_converge)
    monkeypatch.setattr(escape_chain, "converge_all",
                        lambda loop, ws, qs, settling: [banded_converge(loop, ws, q, settling) for q in qs])
    exact = exact_rows(loop, ws, 6.0)
    assert exact[0, 2] > 0 and exact[1, 1] == 0 and exact[1, 2] > exact[0, 1] + exact[0, 2]
    est = escape_chain.estimate_chain(loop, ws, MINIMA[0], np.random.default_rng(1), 1500, half_width=6.0)
    assert len(est.minima) == 2 and np.allclose(est.minima[1], MINIMA[1]) and np.all(est.samples == 1500)
    se = np.sqrt(exact * (1 - exact) / 1500)
    assert np.all(np.abs(est.M - exact) <= 4 * se + 1e-12)
    true_chain = escape_chain.ChainEstimate(np.round(exact * 1e9).astype(np.int64), est.minima, 1).chain()
    assert true_chain["c"][0] < true_chain["bound"] - 0.3  # unequal rows: the bound is strict
    pdf = lru_cache(maxsize=4)(lambda key: escape_chain.milestone_pdf(loop, ws, np.array(key), 6.0))
    rng = np.random.default_rng(2)
    runs = [escape_chain.draws_until_target(loop, ws, MINIMA[0], rng, 6.0, minima=escape_chain.LocalMinima(list(est.minima)),
                                  pdf=lambda chi: pdf(tuple(chi))) for _ in range(3000)]
    draws = np.array([r.draws for r in runs])
    assert all(r.target == 0 and len(r.visited) == r.draws and r.visited[0] == 0 for r in runs)
    assert abs(draws.mean() - true_chain["c"][0]) < 4 * draws.std(ddof=1) / np.sqrt(draws.size)


def test_real_closed_loop_settles_in_the_two_traps():
    ws, start = two_traps()
    loop = closed_loop_for(ws)
    inside_u = escape_chain.converge(loop, ws, [26.0, 21.0, 0.0])
    assert inside_u.target == -1 and inside_u.settled and 28.0 < inside_u.end[0] < 32.0
    behind_plate = escape_chain.converge(loop, ws, [41.0, 24.0, 0.0])
    assert behind_plate.target == 0
    trapped = escape_chain.converge(loop, ws, start[:3])
    assert trapped.target == -1 and trapped.settled and 35.5 < trapped.end[0] < 38.5
    minima = escape_chain.LocalMinima([trapped.end])
    assert minima.index(trapped.end + [1.0, 0, 0, 0], register=False) == 0
    assert minima.index(inside_u.end) == 1 and len(minima.states) == 2
