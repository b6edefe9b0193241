"""Pruning of min-of-quadratics sets: the vectorised 2-D arc cover against a one-arc-at-a-time
reference, the sphere branch and bound against dense sampling, and exact 3-D solves against
brute force."""
import numpy as np
import pytest

from sensorplan.models.switched import random_switched_lq
from sensorplan.solvers.switched.exact import brute_force, solve_exact
from sensorplan.solvers.switched.pruning import COVERED, NEEDED, arcs_cover, prune, sphere_cover


def _reference_cover(D) -> bool:
    """Sequential arc cover (the original implementation): sort one candidate's arcs and sweep."""
    a, b, c = D[:, 0, 0], D[:, 0, 1], D[:, 1, 1]
    alpha, half = 0.5 * (a + c), 0.5 * (a - c)
    r = np.hypot(half, b)
    if np.any((r <= 1e-300) & (alpha <= 0.0)):
        return True
    ok = r > 1e-300
    ratio = -alpha[ok] / r[ok]
    if np.any(ratio >= 1.0):
        return True
    arcs = ratio > -1.0
    if not np.any(arcs):
        return False
    phi = np.arctan2(b[ok][arcs], half[ok][arcs])
    width = np.arccos(ratio[arcs])
    start = np.mod(phi + width, 2 * np.pi)
    end = start + (2 * np.pi - 2 * width)
    order = np.argsort(start)
    start, end = start[order], end[order]
    reach = np.maximum.accumulate(np.concatenate(([max(0.0, end.max() - 2 * np.pi)], end)))
    return bool(np.all(start <= reach[:-1]) and reach[-1] >= 2 * np.pi)


def _spd(rng, count, n, shift):
    G = rng.standard_normal((count, n, n))
    return G @ np.swapaxes(G, 1, 2) / n + shift * np.eye(n)


def test_vectorised_arc_cover_matches_reference():
    rng = np.random.default_rng(0)
    P = _spd(rng, 400, 2, 0.2)
    D = P[None, :40] - P[40:][:, None]  # 360 candidates against 40 witnesses
    fast = arcs_cover(D)
    slow = np.array([_reference_cover(row) for row in D])
    assert np.array_equal(fast, slow) and 0 < fast.sum() < len(fast)


def _envelope_gap(P, kept, n, rng, count=40000):
    X = rng.standard_normal((count, n))
    full = np.einsum("si,aij,sj->as", X, P, X).min(0)
    pruned = np.einsum("si,aij,sj->as", X, P[kept], X).min(0)
    return float(np.max((pruned - full) / full))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_sphere_pruning_keeps_envelope_within_slack(n):
    rng = np.random.default_rng(n)
    P = _spd(rng, 60, n, 0.3)
    stats = prune(P, slack=1e-9, method="sphere")
    assert 0 < len(stats.keep) < 60
    assert _envelope_gap(P, stats.keep, n, rng) <= 1e-9 * (1 + 1e-6)
    # every kept matrix is needed: it is the strict minimum somewhere, found by the search itself
    for a in stats.keep:
        others = np.setdiff1d(stats.keep, [a])
        assert sphere_cover(P[[a]], P[others], 1e-9)[0] == NEEDED


def test_sphere_pruning_removes_duplicates_and_dominated():
    rng = np.random.default_rng(5)
    P = _spd(rng, 8, 3, 0.5)
    P = np.concatenate([P, P[:3], P[3:5] + 0.01 * np.eye(3)])  # 3 copies, 2 dominated
    kept = prune(P, slack=1e-10).keep
    assert len(kept) <= 8 and _envelope_gap(P, kept, 3, rng) <= 1e-10
    assert sphere_cover(P[[3]] + 0.01 * np.eye(3), P[:8], 1e-10)[0] == COVERED


def test_sphere_pruning_points_are_where_kept_matrices_win():
    rng = np.random.default_rng(11)
    P = _spd(rng, 200, 3, 0.3)
    stats = prune(P, slack=1e-10, method="sphere")
    known = np.all(np.isfinite(stats.points), axis=1)
    assert known.mean() > 0.9
    x = stats.points[known]
    values = np.einsum("si,aij,sj->sa", x, P[stats.keep], x)
    assert np.array_equal(np.argmin(values, axis=1), np.flatnonzero(known))


def test_hints_change_nothing_but_the_work():
    """Hints (even wrong ones) only decide which matrices skip the search: the kept set is a cover."""
    rng = np.random.default_rng(12)
    P = _spd(rng, 150, 3, 0.3)
    plain = prune(P, slack=1e-10, method="sphere")
    hints = rng.standard_normal((150, 3))
    hints[::3] = np.nan
    hinted = prune(P, slack=1e-10, method="sphere", hints=hints)
    assert _envelope_gap(P, hinted.keep, 3, rng) <= 1e-10 * (1 + 1e-6)
    assert abs(len(hinted.keep) - len(plain.keep)) <= 2


@pytest.mark.parametrize("n, count, shift", [(3, 160, 0.3), (3, 120, 0.05), (4, 60, 0.3)])
def test_witness_list_search_matches_reference(load_reference, n, count, shift):
    """Per-box witness lists and the compiled row tests give the frozen full-list search's verdicts and points."""
    reference = load_reference(__file__, "reference_pruning")
    rng = np.random.default_rng(13 + n + count)
    P = _spd(rng, count, n, shift)
    kept = prune(P, slack=1e-10, method="sphere").keep
    witnesses = P[kept[::2]]
    fast, fast_points = sphere_cover(P, witnesses, 1e-10, return_points=True)
    slow, slow_points = reference.sphere_cover(P, witnesses, 1e-10, return_points=True)
    assert np.array_equal(fast, slow) and np.sum(fast == COVERED) > 0 and np.sum(fast == NEEDED) > 0
    assert np.array_equal(fast_points, slow_points, equal_nan=True)
    exclude = np.arange(len(kept))  # every kept matrix against all of them, each without itself
    fast = sphere_cover(P[kept], P[kept], 1e-10, exclude=exclude)
    assert np.array_equal(fast, reference.sphere_cover(P[kept], P[kept], 1e-10, exclude=exclude))


@pytest.mark.parametrize("n", [3, 4])
def test_box_witness_lists_find_the_two_lowest_at_directions(n):
    """Directions against their boxes' witness lists: the same lowest matrix and values as all matrices."""
    from sensorplan.solvers.switched.pruning import _two_lowest_by_boxes, forms, sphere_directions

    rng = np.random.default_rng(21 + n)
    P = _spd(rng, 2000, n, 0.1)
    X = np.vstack([sphere_directions(n, 3000, seed=n), -np.eye(n), [[1.0] * n]])
    best, lowest, second = _two_lowest_by_boxes(P, X)
    F = np.sort(forms(P, X), axis=0)
    assert np.array_equal(best, np.argmin(forms(P, X), axis=0))
    assert np.allclose(lowest, F[0], rtol=1e-13) and np.allclose(second, F[1], rtol=1e-13)


def test_sphere_and_arc_cover_agree_in_2d():
    rng = np.random.default_rng(9)
    P = _spd(rng, 80, 2, 0.2)
    exact, sphere = prune(P), prune(P, slack=1e-10, method="sphere")
    assert set(sphere.keep) <= set(exact.keep) or len(sphere.keep) == len(exact.keep)
    assert _envelope_gap(P, sphere.keep, 2, rng) <= 1e-10 and _envelope_gap(P, exact.keep, 2, rng) <= 1e-14


# (seed, modes, horizon): 3-D instances with M^N <= 4096, against brute force
BRUTE_3D = [(s, 2, 12) for s in range(3)] + [(s, 3, 7) for s in range(3, 5)]


@pytest.mark.parametrize("seed,modes,horizon", BRUTE_3D)
def test_exact_3d_certified_against_brute_force(seed, modes, horizon):
    problem = random_switched_lq(np.random.SeedSequence([3, horizon, seed]), n_modes=modes, n_states=3,
                                 N=horizon)
    exact = solve_exact(problem, slack=5e-11)
    reference, _ = brute_force(problem)
    assert abs(exact.cost - reference) <= 1e-9 * reference
    assert exact.lower_bound <= reference * (1 + 1e-13) <= exact.upper_bound * (1 + 2e-13)
    assert exact.certificate <= 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("seed,modes,horizon", [(s, 2, 12) for s in range(3, 13)] + [(s, 3, 7) for s in range(5, 10)])
def test_exact_3d_certified_against_brute_force_many(seed, modes, horizon):
    test_exact_3d_certified_against_brute_force(seed, modes, horizon)


def test_relaxed_mode_cap_is_certified():
    problem = random_switched_lq(np.random.SeedSequence([4, 6, 0]), n_modes=2, n_states=4, N=6)
    reference, _ = brute_force(problem)
    capped = solve_exact(problem, slack=1e-6, max_set_size=10)
    assert capped.max_set_size <= 10 or np.max(capped.slack) >= 0.1
    assert capped.lower_bound <= reference * (1 + 1e-12) <= capped.upper_bound * (1 + 1e-12)
    assert capped.certificate > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_exact_3d_n20_certified(seed):
    """The benchmark's 3-D instances (2-3 modes, N = 20): certified to 1e-8 relative (minutes each)."""
    problem = random_switched_lq(np.random.SeedSequence([3, 20, seed]), n_states=3, N=20)
    exact = solve_exact(problem)
    assert exact.certificate <= 1e-8 and exact.undecided == 0
    assert abs(exact.cost - exact.upper_bound) <= 1e-12 * exact.cost
