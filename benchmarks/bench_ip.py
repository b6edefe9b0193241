"""Benchmark: closed-loop simulation of the IP switched controller vs real time.

Prints the ratio simulated time / wall-clock time (target >= 100; also per process CPU
time, steadier on a shared machine) for one robot over the
5.1 horizon (20 s, 20 Hz controller) in (a) the single-target workspace of Fig. 5.2 and
(b) a random medium-density workspace (27 targets, 17 obstacles), and for (c) three robots
in (b). Build time of the CasADi functions is excluded (built once per target count and
reused by every simulation). Run: ``python benchmarks/bench_ip.py`` (about 15 s).
"""
from __future__ import annotations

import json
import time

import numpy as np

from sensorplan.models import geometry as geo
from sensorplan.models.potential import PotentialParameters
from sensorplan.solvers.potential.controller import closed_loop, closed_loop_for, simulate, simulate_team
from sensorplan.solvers.potential.scenarios import single_target, start_around
def _ratio(run, t_final, repeat=3):
    """Simulated time over the best wall time and over the best process CPU time."""
    best, best_cpu = np.inf, np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return t_final / best, t_final / best_cpu


def main() -> dict:
    rng = np.random.default_rng(0)
    t_final = 20.0
    ws1 = single_target(rng)
    loop1 = closed_loop(1, params=PotentialParameters(walls=False), n_slots=0)
    chi1 = start_around(rng, ws1.targets[0].centroid.coords[0])
    r1, w1 = _ratio(lambda: simulate(loop1, ws1, chi1, t_final, measure=False), t_final)

    ws2 = geo.random_workspace(rng, 27, 17)
    loop2 = closed_loop_for(ws2)
    chi2 = np.r_[geo.free_configuration(rng, ws2, geo.Robot()), 0.0]
    r2, w2 = _ratio(lambda: simulate(loop2, ws2, chi2, t_final), t_final)

    loop3 = closed_loop_for(ws2, n_robots=3)
    chis = [np.r_[geo.free_configuration(rng, ws2, geo.Robot()), 0.0] for _ in range(3)]
    r3, w3 = _ratio(lambda: simulate_team(loop3, ws2, chis, t_final), t_final, repeat=2)
    out = {"single_target_realtime_ratio": r1, "single_target_cpu_ratio": w1,
           "medium_density_realtime_ratio": r2, "medium_density_cpu_ratio": w2,
           "three_robots_realtime_ratio": r3, "three_robots_cpu_ratio": w3, "target_ratio": 100}
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
