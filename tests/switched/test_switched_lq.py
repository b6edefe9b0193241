"""Exact switched LQR vs brute force, SDRE, multiple-shooting QP/MINLP/relaxation, and the CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.models.switched import SwitchedLQ, chapter6_example, random_switched_lq
from sensorplan.solvers.switched.shooting import fixed_sequence_qp, solve_minlp, solve_relaxed
from sensorplan.solvers.switched.sdre import solve_sdre
from sensorplan.solvers.switched.exact import (brute_force, fixed_sequence_lq, fixed_sequence_riccati,
                                             infinite_horizon_gains, prune, solve_exact)

# (seed, modes, states, horizon): 24 random instances, horizons up to 12, M^N <= 4096.
CASES = ([(s, 2, 2, 12) for s in range(6)] + [(s, 3, 2, 7) for s in range(6, 10)]
         + [(s, 2, 3, 8) for s in range(10, 14)] + [(s, 2, 4, 8) for s in range(14, 18)]
         + [(s, 3, 3, 5) for s in range(18, 21)] + [(s, 3, 4, 4) for s in range(21, 24)])


@pytest.mark.parametrize("seed,modes,states,horizon", CASES)
def test_exact_equals_brute_force(seed, modes, states, horizon):
    problem = random_switched_lq(seed, n_modes=modes, n_states=states, N=horizon)
    exact = solve_exact(problem, slack=5e-11)
    reference, _ = brute_force(problem)
    assert abs(exact.cost - reference) <= 1e-9 * reference
    assert exact.lower_bound <= reference * (1 + 1e-12) and exact.upper_bound >= reference * (1 - 1e-12)
    assert exact.upper_bound - exact.lower_bound <= 1e-9 * reference


def test_exact_chapter6_certified_and_sets_small():
    exact = solve_exact(chapter6_example(N=40))
    assert exact.lower_bound == exact.upper_bound
    assert abs(exact.cost - exact.upper_bound) <= 1e-9 * exact.cost
    assert exact.max_set_size < 200  # exact 2-D pruning (docs/deviations.md, (6.19), pruning)


def test_pruning_2d_keeps_min_envelope():
    rng = np.random.default_rng(3)
    G = rng.standard_normal((60, 2, 2))
    P = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(2)
    kept = prune(P).keep
    assert 0 < len(kept) < 60
    t = np.linspace(0, np.pi, 20001)
    X = np.stack([np.cos(t), np.sin(t)], 1)
    full = np.einsum("si,aij,sj->as", X, P, X).min(0)
    pruned = np.einsum("si,aij,sj->as", X, P[kept], X).min(0)
    assert np.max(pruned - full) <= 1e-12 * full.max()


def test_fixed_sequence_qp_equals_riccati():
    for problem in (chapter6_example(N=30), random_switched_lq(5, n_modes=3, n_states=3, N=15)):
        modes = np.random.default_rng(1).integers(1, problem.n_modes + 1, problem.N)
        P, _ = fixed_sequence_riccati(problem, modes)
        riccati = float(problem.x0 @ P[0] @ problem.x0)
        qp = fixed_sequence_qp(problem, modes)
        assert abs(qp.cost - riccati) <= 1e-9 * riccati
        assert abs(fixed_sequence_lq(problem, modes).cost - riccati) <= 1e-12 * riccati


@pytest.mark.parametrize("problem", [chapter6_example(N=6), random_switched_lq(2, n_modes=3, n_states=2, N=6)])
def test_relaxed_le_exact_le_minlp_and_sdre(problem):
    exact = solve_exact(problem)
    relaxed = solve_relaxed(problem)
    minlp = solve_minlp(problem)
    sdre = solve_sdre(problem)
    tol = 1e-9 * exact.cost
    assert relaxed.lower_bound <= exact.cost + tol
    assert exact.cost <= minlp.cost + tol and exact.cost <= sdre.cost + tol
    assert abs(minlp.cost - exact.cost) <= 1e-6 * exact.cost  # convex MIQP: bonmin is global


def test_minlp_warm_start_is_the_incumbent_floor():
    problem = random_switched_lq(2, n_modes=3, n_states=2, N=6)
    sdre, exact = solve_sdre(problem), solve_exact(problem)
    minlp = solve_minlp(problem, time_limit_s=60.0, warm_start=sdre)
    assert minlp.cost <= sdre.cost * (1 + 1e-12)
    assert minlp.status.startswith("SUCCESS") and abs(minlp.cost - exact.cost) <= 1e-6 * exact.cost


def test_minlp_node_limit_binds_the_same_on_every_run():
    """A node limit (not a time limit) stops bonmin: the same limited result twice, and a limit that
    does not bind gives the unlimited search's result bit for bit."""
    problem = random_switched_lq(2, n_modes=3, n_states=2, N=6)
    sdre = solve_sdre(problem)
    limited = [solve_minlp(problem, warm_start=sdre, node_limit=1) for _ in range(2)]
    assert all(r.status == "LIMIT_EXCEEDED" for r in limited)
    assert limited[0].cost == limited[1].cost and np.array_equal(limited[0].modes, limited[1].modes)
    free, generous = solve_minlp(problem, warm_start=sdre), solve_minlp(problem, warm_start=sdre, node_limit=10_000)
    assert generous.status == free.status and generous.cost == free.cost


def test_single_mode_riccati_converges_to_dlqr():
    problem = chapter6_example(N=600)
    for mode, (K, S, _) in enumerate(infinite_horizon_gains(problem), start=1):
        P, Kt = fixed_sequence_riccati(problem, np.full(problem.N, mode))
        assert np.allclose(P[0], S, rtol=1e-8)
        assert np.allclose(Kt[0], K, rtol=1e-8)


def test_simulated_cost_and_shapes():
    problem = random_switched_lq(7, n_modes=2, n_states=3, n_controls=2, N=9)
    sol = solve_exact(problem)
    assert sol.u.shape == (9, 2) and sol.x.shape == (10, 3) and sol.modes.shape == (9,)
    assert np.isclose(sol.cost, problem.cost(sol.modes, sol.u), rtol=1e-14)
    assert set(sol.modes) <= {1, 2}


def test_random_instances_seeded():
    a, b = random_switched_lq(11), random_switched_lq(11)
    assert all(np.array_equal(x, y) for x, y in zip(a.A + a.B, b.A + b.B))
    assert 2 <= a.n_modes <= 3 and 2 <= a.n_states <= 4


def _cli(*args, tmp_path):
    return subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", "solve", "switched-lq", *args],
                          capture_output=True, text=True, cwd=tmp_path)


def test_cli_exact_json_certified(tmp_path):
    result = _cli("--method", "exact", "--json", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["lower_bound"] == out["upper_bound"]
    assert len(out["modes"]) == 100 and np.shape(out["u"]) == (100, 1) and np.shape(out["x"]) == (101, 2)
    assert abs(out["cost"] - chapter6_example().cost(out["modes"], out["u"])) <= 1e-9 * out["cost"]
    assert set(out["modes"]) <= {1, 2}


def test_cli_problem_file_toml(tmp_path):
    (tmp_path / "p.toml").write_text(
        'A = [[[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 0.9]], [[0.9, 0.0, 0.0], [0.1, 1.0, 0.0], [0.0, 0.1, 1.0]]]\n'
        'B = [[[0.0], [0.0], [0.1]], [[0.1], [0.0], [0.0]]]\n'
        'Q = [[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], [[2.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5]]]\n'
        'R = [[[1.0]], [[0.5]]]\nPf = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]\nx0 = [1.0, -1.0, 0.5]\nN = 6\n')
    result = _cli("--problem", str(tmp_path / "p.toml"), "--method", "sdre", "--json", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert np.shape(out["x"]) == (7, 3) and out["cost"] >= out["exact_cost"] * (1 - 1e-12)


BAD = {
    "non-square A": ({"A": [[[1, 2]]]}, "A[1]"),
    "wrong B shape": ({"B": [[[1], [2], [3]]]}, "B[1]"),
    "indefinite Q": ({"Q": [[[1, 0], [0, -1]]]}, "Q[1]"),
    "indefinite R": ({"R": [[[-1]]]}, "R[1]"),
    "N < 1": ({"N": 0}, "N"),
    "x0 wrong length": ({"x0": [1, 2, 3]}, "x0"),
    "unknown key": ({"K": 1}, "K"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_cli_bad_input_exit_2(case, tmp_path):
    change, field = BAD[case]
    data = {"A": [[[1, 0.1], [0, 1]]], "B": [[[0], [0.1]]], "Q": [[[1, 0], [0, 1]]], "R": [[[1]]],
            "Pf": [[1, 0], [0, 1]], "x0": [1, 0], "N": 5}
    data.update(change)
    (tmp_path / "p.json").write_text(json.dumps(data))
    result = _cli("--problem", str(tmp_path / "p.json"), "--json", tmp_path=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and result.stdout == ""


@pytest.mark.parametrize("args", [("--horizon", "0"), ("--x0", "1,2,3"), ("--horizon", "abc"), ("--slack", "-1"),
                                  ("--max-set-size", "0"), ("--time-limit", "nan")])
def test_cli_bad_options_exit_2(args, tmp_path):
    result = _cli(*args, tmp_path=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_api_bad_input_names_field():
    with pytest.raises(InputError) as err:
        SwitchedLQ.from_matrices([np.eye(2)], [np.ones((3, 1))], [np.eye(2)], [np.eye(1)], np.eye(2), [1, 0], 3)
    assert err.value.field == "B[1]"


def test_relaxed_pruning_3d_is_certified():
    problem = random_switched_lq(0, n_modes=3, n_states=3, N=5)
    reference, _ = brute_force(problem)
    relaxed = solve_exact(problem, slack=0.05, pruning="lmi")
    assert relaxed.lower_bound <= reference * (1 + 1e-12) <= relaxed.upper_bound * (1 + 2e-12)
    assert abs(relaxed.cost - relaxed.upper_bound) <= 1e-9 * reference
    assert np.all(relaxed.slack <= 0.05 + 1e-12)


def test_lmi_pruning_keeps_envelope_within_slack():
    rng = np.random.default_rng(8)
    G = rng.standard_normal((40, 3, 3))
    P = G @ np.swapaxes(G, 1, 2) + 0.5 * np.eye(3)
    stats = prune(P, slack=0.02, method="lmi")
    X = rng.standard_normal((20000, 3))
    full = np.einsum("si,aij,sj->as", X, P, X).min(0)
    pruned = np.einsum("si,aij,sj->as", X, P[stats.keep], X).min(0)
    assert len(stats.keep) < 40
    assert np.all(pruned <= (1 + stats.slack) * full * (1 + 1e-12))
