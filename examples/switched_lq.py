"""Switched LQ (Chapter 6.3, Fig. 6.3): exact optimum, SDRE (6.19)-(6.20) and hybrid ADP (Appendix B).

The chapter-6 two-mode example (6.15)-(6.18) at horizon 20: the exact
switched-Riccati optimum is the reference; SDRE and a short hybrid-ADP run
report their cost (6.17) and relative gap to it.

Run: ``python examples/switched_lq.py``
"""
from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.adp.hybrid import ADPOptions, solve_switched_lq_adp
from sensorplan.solvers.switched.sdre import solve_sdre
from sensorplan.solvers.switched.exact import solve_exact

problem = chapter6_example(N=20)
exact = solve_exact(problem)
print(f"exact     cost {exact.cost:.6f}  modes {''.join(str(m) for m in exact.modes)}")
sdre = solve_sdre(problem)
print(f"SDRE      cost {sdre.cost:.6f}  gap {(sdre.cost - exact.cost) / exact.cost:+.2%}")
options = ADPOptions(T=40, M=20, critic_hidden=(10, 10), actor_hidden=(6, 6), mode_hidden=(6,),
                     n_init_samples=60, init_iterations=150, classifier_iterations=100, max_cycles=3)
adp = solve_switched_lq_adp(problem, options, seed=0)
costs = [h.cost for h in adp.history]
print(f"hybrid ADP cost per cycle {[round(c, 4) for c in costs]}  final gap {(costs[-1] - exact.cost) / exact.cost:+.2%}")
