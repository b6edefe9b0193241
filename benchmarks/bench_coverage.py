"""Benchmark of the rectangle search (4.85)-(4.86): sweep + segment tree vs brute force.

Prints, in one process: the speed-up over the O(n^3) brute force at n = 2000
(target >= 100x) and time(1e5)/time(1e4) of the sweep (target <= 15, i.e.
O(n log n)).  Run: ``python benchmarks/bench_coverage.py`` (about 30 s on an idle
machine; pure-Python timings are sensitive to load, re-measure when idle).
"""
from __future__ import annotations

import json
import time

import numpy as np

from sensorplan.solvers.camera.coverage import brute_force_rectangle, max_weight_rectangle


def _case(n, rng):
    pts = rng.uniform(0, 100, size=(n, 2))
    return pts, rng.exponential(size=n), 10.0, 10.0


def _best_time(func, args, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        func(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> dict:
    rng = np.random.default_rng(0)
    case = _case(2000, rng)
    t_sweep = _best_time(max_weight_rectangle, case, 5)
    t_brute = _best_time(brute_force_rectangle, case, 1)
    assert abs(max_weight_rectangle(*case)[2] - brute_force_rectangle(*case)[2]) < 1e-9
    t4 = _best_time(max_weight_rectangle, _case(10_000, rng), 5)
    t5 = _best_time(max_weight_rectangle, _case(100_000, rng), 3)
    out = {
        "n2000_sweep_s": t_sweep,
        "n2000_brute_s": t_brute,
        "speedup_n2000": t_brute / t_sweep,
        "t1e4_s": t4,
        "t1e5_s": t5,
        "scaling_1e5_over_1e4": t5 / t4,
    }
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    from sensorplan.studies.blas import single_threaded_blas

    single_threaded_blas()  # the shared 2-core machine: see sensorplan.studies.blas
    main()
