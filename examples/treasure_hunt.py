"""Treasure hunt (Chapter 5.1, Tables 5.1-5.2): information potential (IP) vs classical potential field (PF).

One random 60 m x 60 m workspace (15 targets, 10 obstacles, the "low" density of
Table 5.1), three robots, 20 s; prints the metrics N_c (5.1), D (5.3) and eta (5.2)
per method. The full comparison (with RRT, IRD, CD and 20 replicates) is
``sensorplan study run treasure-hunt``.

Run: ``python examples/treasure_hunt.py``
"""
import numpy as np

from sensorplan.solvers.potential.treasure_hunt import draw_scenario, run_method
scenario = draw_scenario(np.random.default_rng(1), n_targets=15, n_obstacles=10)
print(f"{len(scenario.workspace.targets)} targets, {len(scenario.workspace.obstacles)} obstacles")
for method in ("IP", "PF"):
    metrics = run_method(scenario, method, horizon=20.0, rng=np.random.default_rng(2))
    print(method, {k: round(float(v), 3) for k, v in metrics.items() if np.isscalar(v)})
