"""Benchmark: exact switched LQR (pruned switched-Riccati sets) against the state dimension n and N.

Three tables:

* ``growth`` -- the chapter-6 example (6.16)-(6.18) and seeded random 2-D
  instances at N = 25..200: wall time, ``max_k |H_k|``, ``|H_0|``, and the time
  ratio against a baseline in the same process, the SDRE forward-backward
  sweeps (one Riccati matrix per step, :func:`sensorplan.solvers.switched.sdre.solve_sdre`).
* ``dimension`` -- random instances (:func:`sensorplan.models.switched.random_switched_lq`
  with ``SeedSequence([n, N, seed])``) for n = 2, 3, 4 and N = 10, 20, 30, 40:
  wall time, max set size and the certificate ``(upper - lower) / upper``; at
  ``M^N <= 4096`` the brute-force enumeration of all mode sequences
  (:func:`sensorplan.solvers.switched.exact.brute_force`) is timed as the second
  baseline and the costs compared. Per (n, seed) the horizons stop once one run
  exceeds ``--budget`` seconds (reported as skipped). Wall and process CPU
  seconds are both printed (the machine may be shared). n = 4 uses the relaxed
  slack ``--slack4`` (default 5e-8 per step).
* ``worst-2d`` -- the largest sets among 40 seeded 2-D instances at N = 30
  (``SeedSequence([2, 30, 7])``, 3 modes: 2,354 matrices at N = 30, 2,769 at N = 34).
* ``3d`` -- 3-D instances ``SeedSequence([3, N, seed])`` for ``--horizons`` and
  ``--seeds``: time and certificate of the exact solve; a solve that exceeds
  ``--budget`` seconds is stopped and reported as not finished.

Run: ``python benchmarks/bench_switched_lqr.py [--quick] [--json] [--budget S]``.
"""
from __future__ import annotations

import argparse
import json
import signal
import time

import numpy as np

from sensorplan.models.switched import chapter6_example, random_switched_lq
from sensorplan.solvers.switched.exact import brute_force, solve_exact
from sensorplan.solvers.switched.sdre import solve_sdre

RANDOM_SEEDS = (3, 8)  # seeded 2-D instances (3 modes each) of the growth table
DIMENSION_SEEDS = (0, 1, 2)
HORIZONS = (10, 20, 30, 40)


def _timed(function, *args, **kwargs):
    start = time.perf_counter()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - start


def measure(problem, slack: float = 1e-10) -> dict:
    """Exact solve against the SDRE baseline (and brute force when ``M^N <= 4096``)."""
    cpu = time.process_time()
    exact, exact_s = _timed(solve_exact, problem, slack=slack)
    cpu = time.process_time() - cpu
    sdre, sdre_s = _timed(solve_sdre, problem)
    row = {"N": problem.N, "modes": problem.n_modes, "n": problem.n_states, "exact_s": exact_s, "exact_cpu_s": cpu,
           "sdre_s": sdre_s, "ratio": exact_s / sdre_s, "max_set": int(exact.max_set_size),
           "H0": int(exact.set_sizes[0]), "certificate": float(exact.certificate),
           "cost": float(exact.cost), "sdre_gap": float((sdre.cost - exact.cost) / exact.cost),
           "undecided": int(exact.undecided)}
    if problem.n_modes ** problem.N <= 4096:
        (reference, _), brute_s = _timed(brute_force, problem)
        row.update(brute_s=brute_s, brute_ratio=exact_s / brute_s,
                   brute_rel_diff=float(abs(exact.cost - reference) / reference))
    return row


def slope(rows, key) -> float:
    N = np.log([r["N"] for r in rows])
    y = np.log([max(r[key], 1e-12) for r in rows])
    return float(np.polyfit(N, y, 1)[0]) if len(rows) > 1 else float("nan")


def growth_table(quick: bool) -> dict:
    horizons = (25, 50) if quick else (25, 50, 100, 200)
    cases = {"chapter6": lambda N: chapter6_example(N=N)}
    for seed in RANDOM_SEEDS:
        cases[f"random-2d-seed{seed}"] = lambda N, s=seed: random_switched_lq(s, n_states=2, N=N)
    report = {}
    for name, make in cases.items():
        rows = [measure(make(N)) for N in horizons]
        report[name] = {"rows": rows, "time_exponent": slope(rows, "exact_s"),
                        "set_size_exponent": slope(rows, "max_set")}
    return report


def dimension_table(quick: bool, budget_s: float, slack4: float) -> dict:
    report = {}
    for n in (2, 3, 4):
        for seed in DIMENSION_SEEDS[:1] if quick else DIMENSION_SEEDS:
            rows, over = [], False
            horizons = ((6, 10) if n == 4 else (10, 20)) if quick else ((6,) + HORIZONS if n == 4 else HORIZONS)
            for N in horizons:
                if over:
                    rows.append({"N": N, "n": n, "skipped": f"previous horizon took > {budget_s:g} s"})
                    continue
                problem = random_switched_lq(np.random.SeedSequence([n, N, seed]), n_states=n, N=N)
                rows.append(measure(problem, slack=slack4 if n == 4 else 1e-10))
                over = rows[-1]["exact_s"] > budget_s
            report[f"n{n}-seed{seed}"] = {"rows": rows}
    return report


def worst_2d(quick: bool) -> dict:
    problem = random_switched_lq(np.random.SeedSequence([2, 30, 7]), n_states=2, N=30 if quick else 34)
    return {"2d-seed7-3modes": {"rows": [measure(problem)]}}


class _OverBudget(Exception):
    pass


def _raise_over_budget(signum, frame):
    raise _OverBudget


def three_d(horizons, seeds, budget_s: float) -> dict:
    """Exact 3-D solves; each stopped (SIGALRM) after ``budget_s`` seconds."""
    report = {}
    previous = signal.signal(signal.SIGALRM, _raise_over_budget)
    try:
        for N in horizons:
            for seed in seeds:
                problem = random_switched_lq(np.random.SeedSequence([3, N, seed]), n_states=3, N=N)
                signal.alarm(int(np.ceil(budget_s)))
                try:
                    row = measure(problem)
                except _OverBudget:
                    row = {"N": N, "n": 3, "skipped": f"not finished in {budget_s:g} s"}
                finally:
                    signal.alarm(0)
                report[f"n3-seed{seed}-N{N}"] = {"rows": [row]}
    finally:
        signal.signal(signal.SIGALRM, previous)
    return report


def _print(report: dict) -> None:
    print(f"{'case':22s} {'N':>4s} {'M':>2s} {'n':>2s} {'exact s':>9s} {'cpu s':>8s} {'sdre s':>8s} {'ratio':>8s} "
          f"{'max|H|':>7s} {'cert':>8s} {'brute s':>8s} {'|diff|':>8s} {'sdre gap':>9s}")
    for table in report.values():
        for name, entry in table.items():
            for r in entry["rows"]:
                if "skipped" in r:
                    print(f"{name:22s} {r['N']:4d}    {r['n']:2d}  skipped: {r['skipped']}")
                    continue
                brute = (f"{r['brute_s']:8.3f} {r['brute_rel_diff']:8.1e}" if "brute_s" in r
                         else f"{'-':>8s} {'-':>8s}")
                print(f"{name:22s} {r['N']:4d} {r['modes']:2d} {r['n']:2d} {r['exact_s']:9.3f} {r['exact_cpu_s']:8.3f} "
                      f"{r['sdre_s']:8.3f} {r['ratio']:8.1f} {r['max_set']:7d} {r['certificate']:8.1e} "
                      f"{brute} {r['sdre_gap']:9.2e}")
            if "time_exponent" in entry:
                print(f"{name:22s} growth: time ~ N^{entry['time_exponent']:.2f}, "
                      f"max set ~ N^{entry['set_size_exponent']:.2f}")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small horizons and one seed per dimension")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--budget", type=float, default=120.0,
                        help="seconds per exact solve before larger horizons of that instance are skipped")
    parser.add_argument("--slack4", type=float, default=5e-8, help="per-step relative slack for n = 4")
    parser.add_argument("--tables", default="growth,dimension,worst-2d",
                        help="comma-separated subset of growth, dimension, worst-2d, 3d")
    parser.add_argument("--horizons", default="20,25,30", help="3d table: comma-separated horizons")
    parser.add_argument("--seeds", default="0,1,2", help="3d table: comma-separated seeds")
    args = parser.parse_args(argv)
    tables = {"growth": lambda: growth_table(args.quick),
              "dimension": lambda: dimension_table(args.quick, args.budget, args.slack4),
              "worst-2d": lambda: worst_2d(args.quick),
              "3d": lambda: three_d([int(v) for v in args.horizons.split(",")],
                                    [int(v) for v in args.seeds.split(",")], args.budget)}
    report = {name: tables[name]() for name in args.tables.split(",")}
    if args.json:
        print(json.dumps(report))
    else:
        _print(report)
    return report


if __name__ == "__main__":
    main()
