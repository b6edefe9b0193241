"""Study ``visibility-example``: Fig. 5.12 -- one realisation tracked by optimized visibility and the potential tracker.

One target trajectory of section 5.3 (alpha = pi/6, gamma = 2.5 m, dt = 0.2 s,
``steps`` steps; the realisation is the grid's ``realisation`` number, so the
figure, drawn for the first realisation, does not depend on the engine's seed)
is tracked by Algorithm A.1 and by the potential tracker on the same target
and noise draws; the claim compares them over the realisations. Reported: beta,
the first step at which each loses the target for good (no detection in the
remaining steps, -1 if never), and the EKF's robot and target position errors
over time with their 2-sigma bands (figure ``visibility_ekf_errors.png``).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from sensorplan.models.tracking import TrackingParameters
from sensorplan.solvers.visibility.simulation import Run, simulate
from sensorplan.solvers.visibility.controllers import optimized_visibility_controller, potential_controller
from sensorplan.studies import claims, plots
from sensorplan.studies.study import Study

CONTROLLERS = {"opt": optimized_visibility_controller, "pot": potential_controller}
LABELS = {"opt": "optimized visibility (A.1)", "pot": "potential tracker"}


def simulate_both(point) -> dict[str, Run]:
    params = TrackingParameters(alpha=float(point["alpha"]), gamma=float(point["gamma"]))
    return {name: simulate(c, params=params, steps=int(point["steps"]), seed=int(point["realisation"]))
            for name, c in CONTROLLERS.items()}


def lost_at(run: Run) -> int:
    """First step after which the target is never detected again (-1: detected at the last step)."""
    if run.detected[-1]:
        return -1
    seen = np.flatnonzero(run.detected)
    return int(seen[-1] + 1) if seen.size else 0


def run(point, seed):
    runs = simulate_both(point)
    out = {}
    for name, r in runs.items():
        out[f"beta_{name}"] = r.beta
        out[f"lost_at_{name}"] = lost_at(r)
        out[f"robot_rmse_{name}"] = float(np.sqrt(np.mean(np.sum((r.truth[:, 0:2] - r.estimate[:, 0:2])**2, 1))))
        out[f"target_rmse_{name}"] = float(np.sqrt(np.mean(np.sum((r.truth[:, 3:5] - r.estimate[:, 3:5])**2, 1))))
    return out


def plot_example(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.12 (trajectories) and the EKF errors over time, re-simulated from the stored grid point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    point = results.sort_values("realisation").iloc[0].to_dict()
    runs = simulate_both(point)  # deterministic in the grid point: the row's own numbers
    dt = TrackingParameters().dt
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (name, r) in zip(axes, runs.items()):
        ax.plot(r.truth[:, 3], r.truth[:, 4], "k-", lw=1, label="target")
        ax.plot(r.truth[:, 0], r.truth[:, 1], "b-", lw=1, label="robot")
        ax.plot(r.estimate[:, 3], r.estimate[:, 4], "r:", lw=1, label="target estimate")
        lost = lost_at(r)
        if lost >= 0:
            ax.plot(*r.truth[lost, 3:5], "rx", ms=10, label=f"lost at k={lost}")
        ax.set_title(f"{LABELS[name]}: beta = {r.beta:.1f}%")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7)
    path = plots.save_figure(fig, figures_dir, "visibility_example.png")
    paths.append(path)

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, (name, r) in enumerate(runs.items()):
        t = dt * np.arange(len(r.truth))
        for row, (sl, what) in enumerate(((slice(0, 2), "robot"), (slice(3, 5), "target"))):
            ax = axes[row, col]
            err = r.truth[:, sl] - r.estimate[:, sl]
            for j, axis_name in enumerate("xy"):
                ax.plot(t, err[:, j], lw=1, label=f"{axis_name} error")
                ax.fill_between(t, -2 * r.std[:, sl][:, j], 2 * r.std[:, sl][:, j], alpha=0.15)
            ax.set_title(f"{LABELS[name]}: {what} position error (m), 2-sigma bands", fontsize=9)
            ax.legend(fontsize=7)
        axes[1, col].set_xlabel("time (s)")
    path = plots.save_figure(fig, figures_dir, "visibility_ekf_errors.png")
    paths.append(path)
    return paths


STUDY = Study(
    name="visibility-example",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"alpha": [np.pi / 6], "gamma": [2.5], "steps": [300], "realisation": list(range(10))},
    quick_grid={"alpha": [np.pi / 6], "gamma": [2.5], "steps": [80], "realisation": [0]},
    run=run,
    replicates=1,
    quick_replicates=1,
    claims=(claims.exceeds("beta_opt", "beta_pot", "optimized visibility keeps the target in the FOV longer than the "
                           "potential tracker (paired over realisations)", "Fig. 5.12, Sec. 5.3",
                           id="opt-visibility-keeps-target", min_n=5, unit="percentage points"),),
    plots=(plot_example,),
)
