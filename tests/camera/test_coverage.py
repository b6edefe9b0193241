"""Rectangle search (4.85)-(4.86) against brute force."""
import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.solvers.camera.coverage import (
    best_zoom_rectangle,
    brute_force_rectangle,
    max_weight_rectangle,
    rectangle_weight,
)


def _random_case(rng, kind):
    n = int(rng.integers(1, 60))
    if kind == "grid":  # duplicate coordinates, points exactly on edges
        pts = rng.integers(0, 6, size=(n, 2)).astype(float)
        lx, ly = float(rng.integers(0, 4)), float(rng.integers(0, 4))
    elif kind == "ties":  # equal weights -> many ties
        pts = rng.uniform(0, 10, size=(n, 2))
        lx, ly = rng.uniform(0.5, 5, size=2)
        return pts, np.ones(n), lx, ly
    else:
        pts = rng.uniform(-5, 5, size=(n, 2))
        lx, ly = rng.uniform(0.1, 6, size=2)
    w = rng.exponential(size=n) * (rng.uniform(size=n) > 0.2)
    return pts, w, lx, ly


@pytest.mark.parametrize("kind", ["grid", "ties", "continuous"])
def test_equals_brute_force(kind):
    rng = np.random.default_rng(["grid", "ties", "continuous"].index(kind))
    for _ in range(80):
        pts, w, lx, ly = _random_case(rng, kind)
        x, y, value = max_weight_rectangle(pts, w, lx, ly)
        _, _, ref = brute_force_rectangle(pts, w, lx, ly)
        assert abs(value - ref) <= 1e-9
        assert abs(rectangle_weight(pts, w, x, y, lx, ly) - value) <= 1e-12


def test_boundary_points_count():
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0], [1.0 + 1e-9, 0.5]])
    x, y, value = max_weight_rectangle(pts, np.ones(5), 1.0, 1.0)
    assert value == 4.0 and (x, y) == (0.0, 0.0)


def test_zero_size_rectangle_stacks_duplicates():
    pts = np.array([[2.0, 3.0], [2.0, 3.0], [5.0, 5.0]])
    assert max_weight_rectangle(pts, [1.0, 1.5, 2.0], 0.0, 0.0) == (2.0, 3.0, 2.5)


def test_best_zoom_level():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 10, size=(100, 2))
    w = rng.uniform(size=100)
    choice = best_zoom_rectangle(pts, [w, 3 * w], [(4.0, 4.0), (2.0, 2.0)])
    values = [max_weight_rectangle(pts, w, 4, 4)[2], max_weight_rectangle(pts, 3 * w, 2, 2)[2]]
    assert choice.level == int(np.argmax(values)) and choice.weight == max(values)


def test_bad_input():
    with pytest.raises(InputError, match="weights"):
        max_weight_rectangle([[0, 0]], [-1.0], 1, 1)
    with pytest.raises(InputError, match="points"):
        max_weight_rectangle([[0, 0, 0]], [1.0], 1, 1)
    with pytest.raises(InputError, match="lx"):
        max_weight_rectangle([[0, 0]], [1.0], -1, 1)
    assert max_weight_rectangle(np.zeros((0, 2)), [], 1, 1) == (0.0, 0.0, 0.0)


def _mission_like(rng):
    """Clouds of particles with equal weights per field (many exact ties), as in camera-intruder."""
    targets, fields = int(rng.integers(1, 5)), int(rng.integers(1, 7))
    centres = rng.uniform(2, 18, (targets, 1, 1, 2))
    pts = (centres + rng.normal(0, 1.5, (targets, fields, 50, 2))).reshape(-1, 2)
    w = np.repeat(rng.dirichlet(np.ones(targets * fields)) / 50, 50)
    w[rng.uniform(size=w.size) < 0.3] = 0.0  # particles ruled out by an empty measurement
    return pts, w, *rng.uniform(1, 9, 2)


@pytest.mark.parametrize("kind", ["grid", "ties", "continuous", "mission"])
def test_compiled_sweep_equals_the_python_sweep(kind, reference_coverage):
    """Same corner and weight bit for bit, ties included: the same float operations in the same order."""
    rng = np.random.default_rng(10 + ["grid", "ties", "continuous", "mission"].index(kind))
    for _ in range(60):
        case = _mission_like(rng) if kind == "mission" else _random_case(rng, kind)
        assert max_weight_rectangle(*case) == reference_coverage.max_weight_rectangle_python(*case)
