"""Study ``visibility-sweep``: Fig. 5.13 -- detection percentage beta against the FOV's opening angle and radius.

For every (alpha, gamma) of the grid and every replicate seed, one target
trajectory of section 5.3 (constant velocity, sigma = 0.5, dt = 0.2 s,
W = [-50, 50]^2, v_max = 3 m/s, w_max = 0.5 rad/s, the noise levels of 5.3)
is tracked by three controllers on the *same* target and noise realisation
(common random numbers): optimized visibility (Algorithm A.1, eta = 1,
epsilon = 1e-3), the potential tracker (5.5)-(5.7) and the information MPC
(``mpc_horizon`` steps; 0 skips it). beta = detections / steps (%). The claim
"optimized visibility detects more than the potential tracker" is tested per
grid cell on the paired differences (a family of 16 cells, Holm-corrected);
"the MPC detects at least as much as A.1" (at most 2 percentage points less)
likewise.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from sensorplan.models.tracking import TrackingParameters
from sensorplan.solvers.visibility.simulation import simulate
from sensorplan.solvers.visibility.controllers import optimized_visibility_controller, potential_controller
from sensorplan.solvers.visibility.mpc import InformationMPC
from sensorplan.studies import claims, plots
from sensorplan.studies.claims import t_interval
from sensorplan.studies.study import Study

METHODS = ("opt", "pot", "mpc")
LABELS = {"opt": "optimized visibility (A.1)", "pot": "potential tracker (5.5)-(5.7)", "mpc": "information MPC"}


def run(point, seed):
    """beta of the three controllers on one target realisation, plus tracking errors."""
    params = TrackingParameters(alpha=float(point["alpha"]), gamma=float(point["gamma"]))
    steps = int(point["steps"])
    horizon = int(point.get("mpc_horizon", 0))
    controllers = {"opt": optimized_visibility_controller, "pot": potential_controller}
    if horizon > 0:
        controllers["mpc"] = InformationMPC(params, horizon=horizon)
    out = {}
    for name in METHODS:
        if name not in controllers:
            out[f"beta_{name}"] = float("nan")
            out[f"target_rmse_{name}"] = float("nan")
            continue
        result = simulate(controllers[name], params=params, steps=steps, seed=seed)
        error = np.linalg.norm(result.truth[1:, 3:5] - result.estimate[1:, 3:5], axis=1)
        out[f"beta_{name}"] = result.beta
        out[f"target_rmse_{name}"] = float(np.sqrt(np.mean(error**2)))
    out["mpc_failures"] = int(getattr(controllers.get("mpc"), "failures", 0))
    return out


def _slice_plot(ax, results, axis, fixed_name, fixed_value):
    cell = results[np.isclose(results[fixed_name], fixed_value)]
    if cell.empty:
        fixed_value = results[fixed_name].iloc[0]
        cell = results[np.isclose(results[fixed_name], fixed_value)]
    values = np.sort(cell[axis].unique())
    for index, (name, marker) in enumerate(zip(METHODS, "osd")):
        stats = [t_interval(cell.loc[np.isclose(cell[axis], v), f"beta_{name}"]) for v in values]
        means = np.array([m for m, _ in stats])
        if not np.isfinite(means).any():
            continue
        low = np.array([m - lo if np.isfinite(lo) else 0.0 for m, (lo, _) in stats])
        high = np.array([hi - m if np.isfinite(hi) else 0.0 for m, (_, hi) in stats])
        # dodge the markers sideways by a fraction of a slot, on evenly spaced slots
        ax.errorbar(np.arange(len(values)) + 0.12 * (index - 1), means, yerr=[low, high], marker=marker,
                    capsize=3, ls="-", label=LABELS[name])
    ax.set_xticks(np.arange(len(values)), [_tick(axis, v) for v in values])
    ax.set_ylabel("detection percentage beta (%)")
    ax.set_ylim(-5, 105)  # a percentage (small samples give intervals beyond it)
    ax.set_title(f"{fixed_name} = {_tick(fixed_name, fixed_value)}; mean and 95% t interval", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _tick(axis: str, value: float) -> str:
    """Opening angles as fractions of pi, radii in metres."""
    if axis == "alpha":
        ratio = math.pi / float(value)
        return f"pi/{ratio:.0f}" if abs(ratio - round(ratio)) < 1e-6 else f"{float(value):.3g}"
    return f"{float(value):g} m"


def plot_sweep(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.13: beta (mean, 95% t interval) vs alpha at gamma = 2.5 and vs gamma at alpha = pi/6."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    _slice_plot(axes[0], results, "alpha", "gamma", 2.5)
    axes[0].set_xlabel("opening angle alpha (rad)")
    _slice_plot(axes[1], results, "gamma", "alpha", math.pi / 6)
    axes[1].set_xlabel("radius gamma (m)")
    path = plots.save_figure(fig, figures_dir, "visibility_sweep.png")
    return [path]


STUDY = Study(
    name="visibility-sweep",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"alpha": [math.pi / 12, math.pi / 6, math.pi / 3, math.pi / 2], "gamma": [1.5, 2.5, 3.5, 5.0],
          "steps": [300], "mpc_horizon": [3]},
    quick_grid={"alpha": [math.pi / 6], "gamma": [2.5], "steps": [50], "mpc_horizon": [3]},
    run=run,
    replicates=10,
    quick_replicates=2,
    claims=(
        claims.exceeds("beta_opt", "beta_pot", "optimized visibility (A.1) detects more than the potential tracker, "
                       "at every opening angle alpha and radius gamma", "Fig. 5.13, Sec. 5.3",
                       id="opt-visibility-beats-potential", by=("alpha", "gamma"), family_size=16, min_n=5,
                       unit="percentage points"),
        claims.exceeds("beta_mpc", "beta_opt", "the receding-horizon information MPC detects at least as much as "
                       "Algorithm A.1 (at most 2 percentage points less), at every alpha and gamma", "ours",
                       id="mpc-not-worse-than-a1", margin=-2.0, by=("alpha", "gamma"), family_size=16, min_n=5,
                       unit="percentage points"),
    ),
    plots=(plot_sweep,),
)
