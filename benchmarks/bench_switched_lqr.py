"""Benchmark: exact switched LQR (pruned switched-Riccati sets) against N.

For N = 25, 50, 100, 200 on the chapter-6 example (6.16)-(6.18) and on seeded
random 2-D instances (:func:`sensorplan.models.switched.random_switched_lq`),
prints the exact solver's wall time, the maximum and final set sizes
``max_k |H_k|``, ``|H_0|``, whether the bounds are equal, and the time ratio
against a baseline in the same process: the SDRE forward-backward sweeps
(one Riccati matrix per step, :func:`sensorplan.solvers.switched.sdre.solve_sdre`).
The growth exponents are least-squares slopes of log(time) and log(max set
size) against log(N). A 3-D row (2 modes, N = 4..8) shows the near ``M^N``
growth of the exact sets in higher dimension; the "hard" 2-D instance (seed 1,
2 modes) grows fast (2226 matrices at N = 100, about 80 s) and is run to N = 50 only.

Run: ``python benchmarks/bench_switched_lqr.py [--quick] [--json]`` (< 60 s; --quick < 15 s).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sensorplan.models.switched import chapter6_example, random_switched_lq
from sensorplan.solvers.switched.sdre import solve_sdre
from sensorplan.solvers.switched.exact import solve_exact

RANDOM_SEEDS = (3, 8)  # seeded 2-D instances (3 modes each); seed 1 (hard, fast-growing sets) only to N = 50


def measure(problem) -> dict:
    start = time.perf_counter()
    exact = solve_exact(problem)
    exact_s = time.perf_counter() - start
    start = time.perf_counter()
    sdre = solve_sdre(problem)
    sdre_s = time.perf_counter() - start
    return {"N": problem.N, "modes": problem.n_modes, "n": problem.n_states, "exact_s": exact_s,
            "sdre_s": sdre_s, "ratio": exact_s / sdre_s, "max_set": int(exact.max_set_size),
            "H0": int(exact.set_sizes[0]), "certified_equal": bool(exact.lower_bound == exact.upper_bound),
            "cost": float(exact.cost), "sdre_gap": float((sdre.cost - exact.cost) / exact.cost)}


def slope(rows, key) -> float:
    N = np.log([r["N"] for r in rows])
    y = np.log([max(r[key], 1e-12) for r in rows])
    return float(np.polyfit(N, y, 1)[0]) if len(rows) > 1 else float("nan")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 25, 50 only")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    horizons = (25, 50) if args.quick else (25, 50, 100, 200)
    cases = {"chapter6": lambda N: chapter6_example(N=N)}
    for seed in RANDOM_SEEDS:
        cases[f"random-2d-seed{seed}"] = lambda N, s=seed: random_switched_lq(s, n_states=2, N=N)
    report = {}
    cases["random-2d-seed1-hard"] = lambda N: random_switched_lq(1, n_states=2, N=N)
    for name, make in cases.items():
        rows = [measure(make(N)) for N in (horizons[:2] if name.endswith("hard") else horizons)]
        report[name] = {"rows": rows, "time_exponent": slope(rows, "exact_s"),
                        "set_size_exponent": slope(rows, "max_set")}
    rows = [measure(random_switched_lq(2, n_modes=2, n_states=3, N=N)) for N in ((4, 6) if args.quick else (4, 6, 8))]
    report["random-3d-seed2"] = {"rows": rows, "time_exponent": slope(rows, "exact_s"),
                                 "set_size_exponent": slope(rows, "max_set")}
    if args.json:
        print(json.dumps(report))
        return report
    print(f"{'case':22s} {'N':>4s} {'M':>2s} {'n':>2s} {'exact s':>9s} {'sdre s':>8s} {'ratio':>7s} "
          f"{'max|H|':>7s} {'|H0|':>5s} {'LB==UB':>6s} {'cost':>12s} {'sdre gap':>9s}")
    for name, entry in report.items():
        for r in entry["rows"]:
            print(f"{name:22s} {r['N']:4d} {r['modes']:2d} {r['n']:2d} {r['exact_s']:9.3f} {r['sdre_s']:8.3f} "
                  f"{r['ratio']:7.1f} {r['max_set']:7d} {r['H0']:5d} {str(r['certified_equal']):>6s} "
                  f"{r['cost']:12.6g} {r['sdre_gap']:9.2e}")
        print(f"{name:22s} growth: time ~ N^{entry['time_exponent']:.2f}, max set ~ N^{entry['set_size_exponent']:.2f}")
    return report


if __name__ == "__main__":
    main()
