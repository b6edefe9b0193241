"""Study ``ip-ocp-ratio``: time and path length of the IP controller relative to the optimum.

Single-target scenarios (one random convex target, no obstacles, start at rest at
``start_distance`` m, bounds of 5.1). The IP switched controller runs until it is in the goal
cylinder with the goal heading (0.05 rad); the reference is the minimum-time
multiple-shooting OCP of the unicycle to the same goal pose (``sensorplan.ocp``). Reported:
the ratios IP/OCP of time and of path length.
"""
from __future__ import annotations


import numpy as np
import pandas as pd

from sensorplan.models.potential import PotentialParameters
from sensorplan.solvers.potential.controller import closed_loop
from sensorplan.solvers.potential.reference import compare_with_ocp
from sensorplan.solvers.potential.scenarios import single_target, start_around
from sensorplan.studies import claims
from sensorplan.studies.study import Study
from sensorplan.studies import plots


def run(point, seed):
    rng = np.random.default_rng(seed)
    ws = single_target(rng)
    d = float(point["start_distance"])
    chi0 = start_around(rng, ws.targets[0].centroid.coords[0], d, d)
    loop = closed_loop(1, params=PotentialParameters(walls=False), n_slots=0)
    c = compare_with_ocp(loop, ws, chi0)
    return {"ip_time": c.ip_time, "ocp_time": c.ocp_time, "time_ratio": c.time_ratio,
            "ip_length": c.ip_length, "ocp_length": c.ocp_length, "length_ratio": c.length_ratio}


def plot_ratio(results: pd.DataFrame, figures_dir) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    for d, g in results.groupby("start_distance"):
        ax.plot(g["ocp_time"], g["ip_time"], "o", label=f"start {d} m")
    lim = [0, float(max(results["ip_time"].max(), results["ocp_time"].max())) * 1.1]
    ax.plot(lim, lim, "k--", lw=0.8, label="ratio 1")
    ax.set_xlabel("minimum time, OCP (s)"); ax.set_ylabel("IP time to goal pose (s)"); ax.legend()
    path = plots.save_figure(fig, figures_dir, "ip_ocp_ratio.png")
    return [path]


STUDY = Study(
    name="ip-ocp-ratio",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"start_distance": [5.0, 10.0, 15.0]},
    quick_grid={"start_distance": [8.0]},
    run=run,
    replicates=10,
    quick_replicates=10,
    claims=(claims.mean("time_ratio", "the IP controller is slower than the minimum-time OCP (mean time ratio "
                        "IP/OCP above 1; a sanity check of both)", "ours", id="ip-slower-than-ocp", above=1.0,
                        min_n=10, unit="ratio"),),
    plots=(plot_ratio,),
)
