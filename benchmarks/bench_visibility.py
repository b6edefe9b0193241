"""Benchmark: closed-loop simulation of problem 3 (EKF + controller) vs real time.

Prints the ratio simulated time / wall-clock time (target >= 100) of the 5.3
scenario (alpha = pi/6, gamma = 2.5 m, dt = 0.2 s, 300 steps = 60 s, landmark
grid) with (a) optimized visibility (Algorithm A.1 + EKF), (b) the potential
tracker + EKF (the same-process baseline: EKF and simulation cost alone), and
(c) the information MPC (H = 3, 60 steps). CasADi functions are built before
timing. Run: ``python benchmarks/bench_visibility.py [--json]`` (about 30 s).
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from sensorplan.models.tracking import TrackingParameters
from sensorplan.solvers.visibility.simulation import simulate
from sensorplan.solvers.visibility.controllers import optimized_visibility_controller, potential_controller
from sensorplan.solvers.visibility.mpc import InformationMPC


def _ratio(controller, steps, seed, repeat):
    params = TrackingParameters()
    simulate(controller, params=params, steps=5, seed=seed)  # build the CasADi functions
    best, beta = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        run = simulate(controller, params=params, steps=steps, seed=seed)
        best = min(best, time.perf_counter() - t0)
        beta = run.beta
    return {"simulated_s": steps * params.dt, "wall_s": best, "ratio": steps * params.dt / best, "beta": beta}


def main() -> dict:
    out = {}
    for seed in (0, 1):
        out[f"a1_seed{seed}"] = _ratio(optimized_visibility_controller, 300, seed, 3)
        out[f"potential_seed{seed}"] = _ratio(potential_controller, 300, seed, 3)
    out["mpc_h3_seed0"] = _ratio(InformationMPC(TrackingParameters(), horizon=3), 60, 0, 1)
    return out


if __name__ == "__main__":
    results = main()
    if "--json" in sys.argv:
        print(json.dumps(results))
    else:
        for name, r in results.items():
            print(f"{name:18s} simulated {r['simulated_s']:6.1f} s  wall {r['wall_s']:7.3f} s  "
                  f"ratio {r['ratio']:8.1f}  beta {r['beta']:5.1f}%")
