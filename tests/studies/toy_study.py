"""A tiny CPU-bound study for the engine's tests (loaded as a user study file).

Each row integrates a damped oscillator with RK4 in pure Python and draws a
noise term from its seed; ``omega == 13`` raises on purpose unless the file
``$TOY_FIXED`` exists; ``delay_s`` sleeps to make rows slow (the failing-point / --retry-failed test).
"""
import os
import time

import numpy as np

from sensorplan.studies import claims, plots
from sensorplan.studies.study import Study


def run(point, seed):
    if point["omega"] == 13 and not os.path.exists(os.environ.get("TOY_FIXED", "/nonexistent")):
        raise ValueError("omega 13 is unlucky")
    if point["delay_s"]:
        time.sleep(point["delay_s"])
    x, v, dt = 1.0, 0.0, 1e-3
    for _ in range(point["steps"]):
        def f(x, v):
            return v, -point["omega"] ** 2 * x - point["damping"] * v
        k1 = f(x, v)
        k2 = f(x + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(x + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(x + dt * k3[0], v + dt * k3[1])
        x += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    rng = np.random.default_rng(seed)
    noise = float(rng.normal())
    return {"energy": 0.5 * (v * v + point["omega"] ** 2 * x * x), "noise": noise,
            "decayed": bool(abs(x) < 1.0), "label": f"w{point['omega']}",
            "arrays": {"final": np.array([x, v])}}


STUDY = Study(
    name="toy",
    description="Damped oscillator energy after a fixed time (engine test study).",
    grid={"omega": [1, 2, 3, 5, 8, 13], "damping": [0.1, 0.5], "steps": [200], "delay_s": [0.0]},
    quick_grid={"omega": [1, 2], "damping": [0.1]},
    run=run,
    replicates=2,
    quick_replicates=2,
    claims=(
        claims.mean("noise", "the noise has mean zero (CI below 10)", "ours", id="toy-noise", below=10.0, min_n=2),
        claims.exceeds(("energy", {"damping": 0.1}), ("energy", {"damping": 0.5}),
                       "less damping keeps more energy", "ours", id="toy-damping", min_n=2),
        claims.fraction("decayed", "most amplitudes stay below 1", "ours", id="toy-decayed", at_least=0.5,
                        min_n=2),
    ),
    plots=(plots.mean_ci("omega", "energy", hue="damping"),),
)
