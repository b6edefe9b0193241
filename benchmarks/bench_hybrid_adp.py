"""Hybrid ADP: one update of the critic/actor rules vectorised as one CasADi call vs a
per-sample Python loop (the baseline: one call per time step, as B.1-B.2 are written),
and the SX virtual machine vs JIT-compiled C. Prints ratios; runs in < 60 s.

    python benchmarks/bench_hybrid_adp.py [--repeats 20] [--jit]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.adp.functions import Scales, critic_gradient_function
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, HybridADP, Weights
from sensorplan.solvers.switched.adp.problem import mode_functions


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--jit", action="store_true", help="also time the JIT-compiled updates")
    args = parser.parse_args()
    lq = chapter6_example()
    problem = mode_functions(lq)
    rng = np.random.default_rng(0)
    scales = Scales(np.array([0.7, 0.8]), np.array([2000.0, 3000.0]), np.array([5.0]), 800.0)
    learner = HybridADP(problem, ADPOptions(), scales)
    nets = learner.nets
    w = Weights(np.column_stack([nets.critic_net.initial_weights(rng) for _ in range(2)]),
                np.column_stack([nets.actor_net.initial_weights(rng) for _ in range(2)]),
                nets.mode_net.initial_weights(rng))
    roll = learner.simulate(w)
    X, _, _, _, _, mask = learner.critic_inputs(w, [roll])
    targets = np.asarray(nets.critic.map(problem.N)(X, learner.k, w.critic[:, 0], learner.s))
    single = critic_gradient_function(problem, nets, learner.s, 1)

    def vectorised():
        learner.critic_gradient(w.critic, X, learner.k, targets, mask)

    def per_sample():
        for k in range(problem.N):
            single(w.critic, X[:, k], float(k), targets[:, k], mask[:, k])

    t_vec, t_loop = _median_time(vectorised, args.repeats), _median_time(per_sample, max(args.repeats // 4, 3))
    print(f"critic update over N={problem.N}: vectorised {t_vec * 1e3:.2f} ms, per-sample loop "
          f"{t_loop * 1e3:.2f} ms, loop/vectorised = {t_loop / t_vec:.1f}")
    if args.jit:
        start = time.perf_counter()
        jitted = critic_gradient_function(problem, nets, learner.s, problem.N, jit=True)
        build = time.perf_counter() - start
        t_jit = _median_time(lambda: jitted(w.critic, X, learner.k, targets, mask), args.repeats)
        print(f"JIT: compile {build:.1f} s, update {t_jit * 1e3:.2f} ms, SX-VM/JIT = {t_vec / t_jit:.1f}")


if __name__ == "__main__":
    main()
