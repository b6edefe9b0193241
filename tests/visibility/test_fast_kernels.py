"""The fast closed-loop kernels of the visibility family equal their slow references bit for bit."""
import math

import numpy as np
import pytest

from sensorplan.models.tracking import TrackingParameters
from sensorplan.ocp.codegen import find_compiler
from sensorplan.solvers.visibility.controllers import (
    A1_BLOCK, a1_iteration, optimized_visibility_controller, step_detection)
from sensorplan.solvers.visibility.simulation import simulate


def random_iterate(rng, panels):
    q = np.array([rng.normal(), rng.normal(), rng.uniform(-3, 3)])
    mean = q[:2] + 2 * rng.normal(size=2)
    cov = rng.normal(size=(2, 2))
    cov = 0.05 * cov @ cov.T + 0.01 * np.eye(2)
    u = rng.uniform(-1, 1, 2)
    p, g = step_detection(0.2, panels)(u, q, mean, cov, 0.5, 2.5)
    return u, float(p), np.asarray(g).ravel(), q, mean, cov


@pytest.mark.parametrize("compile_c", [False, True])
def test_folded_a1_iteration_is_the_unrolled_block(reference_a1, monkeypatch, compile_c):
    if compile_c:
        if find_compiler() is None:
            pytest.skip("no C compiler")
        monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    from sensorplan.ocp.codegen import compiled

    rng = np.random.default_rng(3)
    for panels in (1, 2):
        fast = compiled(a1_iteration(0.2, panels)).fold(A1_BLOCK)
        assert fast.is_a("MXFunction") and (not compile_c or "External" in repr(fast.find_functions()))
        slow = reference_a1.a1_block(0.2, panels)
        codes = set()
        for _ in range(60):
            u, p, g, q, mean, cov = random_iterate(rng, panels)
            data = np.concatenate([q, mean, cov.ravel(order="F"), [0.5, 2.5, 1.0, 1e-3, 3.0, 0.5]])
            state = np.asarray(fast(np.concatenate([u, [p], g, [0.0, 0.0]]), data)).ravel()
            expected = np.concatenate([np.asarray(v).ravel() for v in slow(u, p, g, q, mean, cov, 0.5, 2.5, 1.0, 1e-3,
                                                                             3.0, 0.5)])
            assert np.array_equal(state, expected)
            codes.add(int(state[5]))
        assert {0, 1} <= codes  # blocks that ran out and blocks that converged


def test_a1_closed_loop_is_the_reference_loop(reference_a1):
    params = TrackingParameters(alpha=math.pi / 2, gamma=5.0)
    fast = simulate(optimized_visibility_controller, params=params, steps=40, seed=1)
    slow = simulate(reference_a1.optimized_visibility_controller, params=params, steps=40, seed=1)
    for field in ("controls", "estimate", "std", "detected", "nees"):
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field


@pytest.mark.slow
def test_mpc_cells_of_one_structure_link_one_object_and_keep_the_bits(load_reference, monkeypatch, tmp_path):
    """Two grid cells whose NLPs differ only in their constants (alpha pi/12 and pi/2 at gamma 3.5 m): one
    compiled object, and closed loops bit for bit those of libraries compiled directly from their C."""
    if find_compiler() is None:
        pytest.skip("no C compiler")
    from pathlib import Path

    from sensorplan.ocp import codegen
    from sensorplan.solvers.visibility.mpc import InformationMPC

    monkeypatch.setenv("SENSORPLAN_COMPILE", "1")
    cells = [TrackingParameters(alpha=math.pi / 12, gamma=3.5), TrackingParameters(alpha=math.pi / 2, gamma=3.5)]

    def loops(cache):
        monkeypatch.setenv("SENSORPLAN_CACHE", str(tmp_path / cache))
        return [simulate(InformationMPC(params, horizon=3), params=params, steps=30, seed=5) for params in cells]

    linked = loops("linked")
    assert len(list(tmp_path.glob("linked/casadi/nlp_structure_*.o"))) == 1
    assert len(list(tmp_path.glob("linked/casadi/nlp_*.so"))) == 2
    reference = load_reference(str(Path(__file__).parents[1] / "ocp" / "test_compiled.py"), "reference_nlp_library")
    monkeypatch.setattr(codegen, "_build_library", reference.build_library)
    for fast, slow in zip(linked, loops("direct")):
        for name in ("controls", "estimate", "std", "detected"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))


def test_the_mpc_guess_in_floats_is_the_casadi_unicycle():
    """The MPC's initial guess rolls (2.11)-(2.12) forward in Python floats: the bits of ``discrete_rhs``."""
    from sensorplan.models.unicycle import discrete_rhs
    from sensorplan.solvers.visibility.simulation import unicycle_step

    rng = np.random.default_rng(11)
    for _ in range(2000):
        q, u = rng.normal(size=3) * [20, 20, 4], rng.uniform(-3, 3, 2)
        fast = unicycle_step(q, u, 0.2)
        assert fast.tobytes() == np.asarray(discrete_rhs(q, u, 0.2), dtype=float).ravel().tobytes()
